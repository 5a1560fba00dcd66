//! The small integers the wire carries in place of names: autoreset modes, crash causes,
//! cameras and error codes. Each is a typed enum here and nowhere else; `tests/schema.rs`
//! writes them with the message layouts into the schema the Python client is checked against.
//!
//! On the wire they stay plain `u8`/`u16` fields, so that a reply's columns decode as numpy
//! arrays and an old client can still read a code it does not know.

/// Defines a wire-code enum: its variants with their numbers and stable names, `ALL`, and the
/// conversions. One list, so a name and a number cannot drift apart.
macro_rules! wire_codes {
    (
        $(#[$meta:meta])*
        pub enum $name:ident: $repr:ty {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr($repr)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value, )*
        }

        impl $name {
            /// Every variant, in number order.
            pub const ALL: &'static [$name] = &[$($name::$variant,)*];

            /// The stable name, as the Python client spells it.
            pub fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )*
                }
            }

            /// The number on the wire.
            pub fn code(self) -> $repr {
                self as $repr
            }

            /// The variant of a number from the wire, if there is one.
            pub fn from_code(code: $repr) -> Option<Self> {
                match code {
                    $( $value => Some($name::$variant), )*
                    _ => None,
                }
            }

            /// `0 (next_step), 1 (same_step), ...`: what a message says is allowed.
            pub fn allowed() -> String {
                Self::ALL.iter().map(|c| format!("{} ({})", c.code(), c.name())).collect::<Vec<_>>().join(", ")
            }
        }
    };
}

wire_codes! {
    /// How a handle's envs restart after an episode ends (`MakeRequest::autoreset`), after
    /// gymnasium's `AutoresetMode`.
    pub enum Autoreset: u8 {
        /// The step after the ending one resets the env and returns its first observation.
        NextStep = 0 => "next_step",
        /// The ending step resets at once; the ended episode's last observation goes in
        /// `final_obs`.
        SameStep = 1 => "same_step",
        /// Never: stepping an ended env is an error until it is reset.
        Disabled = 2 => "disabled",
    }
}

wire_codes! {
    /// Why a flight ended early (`BatchReply::crash`, one per env).
    pub enum Crash: u8 {
        /// No crash.
        None = 0 => "none",
        /// Below the ground plane.
        Ground = 1 => "ground",
        /// Outside the scenario's box.
        OutOfBounds = 2 => "out_of_bounds",
        /// Farther from the reference than the scenario allows.
        PositionError = 3 => "position_error",
        /// A state went non-finite or absurd.
        Diverged = 4 => "diverged",
    }
}

wire_codes! {
    /// The viewpoint of a rendered frame (`RenderRequest::camera`).
    pub enum Camera: u8 {
        /// Follows the vehicle.
        Chase = 0 => "chase",
        /// Still, framing the whole reference.
        Fixed = 1 => "fixed",
    }
}

wire_codes! {
    /// Stable error codes of `ErrorReply::code`. Never renumber; add new ones at the end.
    pub enum ErrorCode: u16 {
        /// The payload is not a valid request of that operation.
        Malformed = 1 => "malformed",
        /// The request's protocol version differs from the server's.
        VersionMismatch = 2 => "version_mismatch",
        /// No environment handle of that number (closed, freed, or never made).
        UnknownHandle = 3 => "unknown_handle",
        /// Actions of the wrong shape, or NaN/inf in them.
        BadAction = 4 => "bad_action",
        /// The scenario is unknown or invalid (unknown key, bad value).
        BadScenario = 5 => "bad_scenario",
        /// The payload exceeds the size limit.
        TooLarge = 6 => "too_large",
        /// Autoreset is disabled and an ended env was stepped.
        NeedsReset = 7 => "needs_reset",
        /// A limit was exceeded (envs per handle, handles per server).
        Limit = 8 => "limit",
        /// A bug in the server.
        Internal = 9 => "internal",
        /// Seeds or reset mask of the wrong length.
        BadReset = 10 => "bad_reset",
        /// The server has as many requests in flight as it allows; retry shortly.
        Busy = 11 => "busy",
        /// The server's policy does not allow what was asked (a viewer sink from the network).
        Forbidden = 12 => "forbidden",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_and_unknown_numbers_are_none() {
        for c in Autoreset::ALL {
            assert_eq!(Autoreset::from_code(c.code()), Some(*c));
        }
        for c in ErrorCode::ALL {
            assert_eq!(ErrorCode::from_code(c.code()), Some(*c));
        }
        assert_eq!(Autoreset::from_code(3), None);
        assert_eq!(Crash::from_code(5), None);
        assert_eq!(Camera::from_code(2), None);
        assert_eq!(ErrorCode::from_code(0), None);
        assert_eq!(Autoreset::allowed(), "0 (next_step), 1 (same_step), 2 (disabled)");
    }
}
