//! The position loop's integral term (`control/integral.rs`, `docs/tuning.md`): off by
//! default and then the paper's PD controller bit for bit; on, it removes the steady-state
//! error a constant wind leaves.

mod common;

use quadzen_sim::frames::Vec3;
use quadzen_sim::scenario::Scenario;
use quadzen_sim::{StepRecord, fly};

/// FNV-1a over the bits of every number a flight logs, step after step.
fn flight_hash(s: &Scenario) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: f64| {
        for b in x.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    let report = fly(s, |r: &StepRecord, _| {
        for x in [r.t, r.e_p, r.c, r.command.c_cmd, r.q.w, r.q.i, r.q.j, r.q.k] {
            eat(x);
        }
        for v in [r.p, r.v, r.w, r.command.w_des, r.command.w_dot_des, r.drag] {
            v.iter().copied().for_each(&mut eat);
        }
        r.rotor_thrust.iter().copied().for_each(&mut eat);
    });
    eat(report.steps as f64);
    h
}

/// Flight hashes of the shipped scenarios under the PD controller, recorded before the
/// integral term existed (`cargo test -p quadzen-sim --test integral_term -- --nocapture`
/// prints them).
const PD_HASHES: [(&str, u64); 2] = [("train_random", 0xa310_32be_4df9_6c18), ("hover", 0xe468_f598_871e_839e)];

#[test]
fn off_by_default_the_flights_are_those_of_the_pd_controller_bit_for_bit() {
    let got: Vec<(&str, u64)> = PD_HASHES.iter().map(|(name, _)| (*name, flight_hash(&common::load(name)))).collect();
    println!("{got:#x?}");
    assert_eq!(got, PD_HASHES, "the default controller's flights changed");
    // Limits alone, without an integral gain, change nothing either.
    let text = common::text("hover")
        .replace("rate_hz = 55.0", "rate_hz = 55.0\ngains = { integral_limit_xy = 0.5, integral_limit_z = 7.0 }");
    let s = Scenario::from_toml(&text, "hover with limits").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(flight_hash(&s), PD_HASHES[1].1);
}

/// Hover in a steady 4 m/s wind along x and a controller that believes the mass 10 % lighter than it is, no
/// gusts, noise or latency; `gains` is the `[controller]` gains table.
fn windy_hover(gains: &str) -> Scenario {
    let text = format!(
        "name = \"windy\"\n[episode]\nduration = 16.0\nwarmup = 12.0\n[plant]\npreset = \"realistic\"\n\
         [plant.wind]\nmean = [4.0, 0.0, 0.0]\ngust_std = [0.0, 0.0, 0.0]\ngust_time_constant = 0.0\n\
         [controller]\nvariant = \"drag-aware\"\nmass = 0.55\ngains = {{ {gains} }}\n\
         [trajectory]\nkind = \"hover\"\nposition = [0.0, 0.0, 2.0]\n"
    );
    Scenario::from_toml(&text, "test").unwrap_or_else(|e| panic!("{e}"))
}

/// Mean position error p - p_ref over the measured window, m.
fn steady_error(s: &Scenario) -> Vec3 {
    let (mut sum, mut n) = (Vec3::zeros(), 0.0);
    let report = fly(s, |r, measured| {
        if measured {
            sum += r.p - r.p_ref;
            n += 1.0;
        }
    });
    assert_eq!(report.crash, None);
    sum / n
}

#[test]
fn the_integral_term_removes_a_constant_winds_steady_state_error() {
    let pd = steady_error(&windy_hover(""));
    let pid = steady_error(&windy_hover("ki_xy = 8.0, ki_z = 8.0"));
    println!("steady error: PD {pd:?}, PID {pid:?}");
    // The PD loop is pushed downwind and sags under the unexpected weight...
    assert!(pd.x > 0.01, "PD x {}", pd.x);
    assert!(pd.z < -0.01, "PD z {}", pd.z);
    // ...and the integral term takes both out.
    assert!(pid.x.abs() < 0.05 * pd.x, "PID x {} against PD {}", pid.x, pd.x);
    assert!(pid.z.abs() < 0.05 * pd.z.abs(), "PID z {} against PD {}", pid.z, pd.z);
    // Clamped at 0.1 m/s^2, the integral cannot cancel the disturbance: anti-windup bites.
    let clamped =
        steady_error(&windy_hover("ki_xy = 8.0, ki_z = 8.0, integral_limit_xy = 0.1, integral_limit_z = 0.1"));
    assert!(clamped.x > 0.5 * pd.x, "clamped x {} against PD {}", clamped.x, pd.x);
}
