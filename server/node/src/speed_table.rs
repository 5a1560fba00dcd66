//! The ramp table of `fly` and `eval`: RMS |E_p| per reference-speed bin (P Fig. 6-7).

use quadzen_sim::{SPEED_BIN_WIDTH, SpeedBins};

/// Prints RMS |E_p| per speed bin, one column per labelled set of bins.
pub fn print(columns: &[(&str, &SpeedBins)]) {
    let rows = columns.iter().map(|(_, b)| b.len()).max().unwrap_or(0);
    print!("  speed m/s ");
    for (label, _) in columns {
        print!(" {label:>14}");
    }
    println!();
    for i in 0..rows {
        print!("  {:4.1}-{:4.1} ", i as f64 * SPEED_BIN_WIDTH, (i + 1) as f64 * SPEED_BIN_WIDTH);
        for (_, b) in columns {
            match b.rms(i) {
                Some(x) => print!(" {:11.2} cm", 100.0 * x),
                None => print!(" {:>14}", "-"),
            }
        }
        println!();
    }
}
