//! The identified coefficients as a scenario's `[controller]` table.

use quadzen_sim::control::DragCoefficients;
use quadzen_sim::scenario::ControllerSpec;
use serde::Deserialize;

use crate::gain::Gain;
use crate::outcome::IdentifyOutcome;
use crate::tune::TuneOutcome;

/// A TOML fragment with a `[controller]` table, `variant = "drag-aware"` and the coefficients,
/// preceded by comments saying where they come from. A scenario file without a `[controller]`
/// table accepts it appended as it is; in one with a table, it replaces that table's `variant`
/// and `drag` lines (the rate and gains stay the scenario's defaults unless given).
pub fn controller_toml(outcome: &IdentifyOutcome, scenario_name: &str, params: &str) -> String {
    let d = outcome.coefficients;
    format!(
        "# Rotor-drag coefficients identified by `quadzen identify` (Nelder-Mead, P §VI)\n\
         # scenario {scenario_name}, parameters {params}, {} iterations ({}), {} flights\n\
         # E_a {:.3} cm at the start ({}), {:.3} cm with these coefficients\n\
         [controller]\n\
         variant = \"drag-aware\"\n\
         drag = {{ dx = {:?}, dy = {:?}, dz = {:?}, kh = {:?} }}\n",
        outcome.iterations,
        outcome.stop,
        outcome.flights,
        100.0 * outcome.start_cost,
        drag_list(&outcome.start),
        100.0 * outcome.cost,
        d.dx,
        d.dy,
        d.dz,
        d.kh,
    )
}

/// A TOML fragment with a `[controller]` table holding every gain of `outcome`, preceded by
/// comments saying how they were found. Appended to a scenario without a `[controller]`
/// table, or as the env's `overrides` (`tomllib.load`), it sets the gains and nothing else
/// (variant, drag, rate stay the scenario's); in a scenario with a `[controller]` table, its
/// `gains` line goes into that table.
pub fn gains_toml(outcome: &TuneOutcome, how: &str) -> String {
    let (e, s) = (&outcome.evaluation, &outcome.start_evaluation);
    let entries: Vec<String> = Gain::ALL
        .iter()
        .map(|g| format!("{} = {:?}", g.name(), g.get(&outcome.gains)))
        .chain(std::iter::once(format!("min_collective = {:?}", outcome.gains.min_collective)))
        .collect();
    format!(
        "# Controller gains tuned by `quadzen tune` (Nelder-Mead on training episodes, docs/tuning.md)\n\
         # {how}\n\
         # {} iterations ({}), {} episodes flown\n\
         # training cost {:.3} cm at the start (E_a {:.3} cm, {} crashes of {}), {:.3} cm with these gains \
         (E_a {:.3} cm, {} crashes), RMS |w_des| {:.2} -> {:.2} rad/s\n\
         [controller]\n\
         gains = {{ {} }}\n",
        outcome.iterations,
        outcome.stop,
        outcome.flights,
        100.0 * s.cost,
        100.0 * s.e_a,
        s.crashes,
        s.episodes,
        100.0 * e.cost,
        100.0 * e.e_a,
        e.crashes,
        s.effort_rates,
        e.effort_rates,
        entries.join(", "),
    )
}

/// Reads a fragment back as the scenario parser does, for checking what was written.
pub fn read_controller_toml(text: &str) -> Result<ControllerSpec, toml::de::Error> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Fragment {
        controller: ControllerSpec,
    }
    toml::from_str::<Fragment>(text).map(|f| f.controller)
}

/// `dx,dy,dz,kh`, as `quadzen fly --drag` takes them.
pub fn drag_list(d: &DragCoefficients) -> String {
    format!("{},{},{},{}", d.dx, d.dy, d.dz, d.kh)
}
