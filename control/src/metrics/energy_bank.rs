//! The energy a passive limb may give back: what the device put into it at the same position,
//! moving the other way.
//!
//! A conservative load on a DoF (stretched tissue, the arm's weight) is a function of position
//! only, so the work the device does against it moving through a position is what it gives
//! back moving back through that position (∮ F dq = 0). Per DoF, the device's work on the limb
//! is deposited in the bin of the position and the direction it was done in; positive work of
//! the limb on the device first withdraws from the deposits made at that position moving the
//! other way, and only the rest is the patient's own. A damper's share is never given back: it
//! stays deposited (dissipated). What this cannot tell apart: a limb pushed one way and then
//! actively pushing back the other way over the same positions reads as a spring.
//!
//! Bins are [`BIN_RAD`] (or [`BIN_M`]) wide, [`BINS`] of them centred on the first position
//! (±128° or ±128 mm; beyond, the end bins). Allocated once, at construction.

/// Position bins per direction.
pub const BINS: usize = 512;

/// Bin width on an angle, rad (0.5°).
pub const BIN_RAD: f64 = 0.5 * core::f64::consts::PI / 180.0;

/// Bin width on a translation, m (0.5 mm).
pub const BIN_M: f64 = 0.5e-3;

/// Deposits per position bin and direction of one DoF, J.
#[derive(Debug, Clone)]
pub struct EnergyBank {
    bin_width: f64,
    origin: f64,
    /// `[moving −, moving +]` per bin.
    bins: Box<[[f64; 2]; BINS]>,
    /// What the limb gave back where nothing was banked, `[moving −, moving +]` per bin (the
    /// arm lowered from where the exercise began: see [`Self::closing_return_j`]).
    owed: Box<[[f64; 2]; BINS]>,
}

impl EnergyBank {
    /// A bank with bins `bin_width` wide (SI unit of the DoF).
    pub fn new(bin_width: f64) -> Self {
        Self {
            bin_width,
            origin: f64::NAN,
            bins: Box::new([[0.0; 2]; BINS]),
            owed: Box::new([[0.0; 2]; BINS]),
        }
    }

    fn bin(&mut self, position: f64) -> Option<usize> {
        if !position.is_finite() {
            return None;
        }
        if self.origin.is_nan() {
            self.origin = position;
        }
        let k = ((position - self.origin) / self.bin_width).round() + (BINS / 2) as f64;
        Some(k.clamp(0.0, (BINS - 1) as f64) as usize)
    }

    /// Banks `energy_j` (≥ 0) the device put into the limb at `position`, moving in the
    /// direction of `displacement`'s sign.
    pub fn deposit(&mut self, position: f64, displacement: f64, energy_j: f64) {
        if let Some(k) = self.bin(position)
            && energy_j > 0.0
        {
            self.bins[k][usize::from(displacement > 0.0)] += energy_j;
        }
    }

    /// Takes up to `energy_j` (≥ 0) the limb gives back at `position` moving in the direction
    /// of `displacement`'s sign from what was deposited there moving the other way; returns
    /// how much of it the bank held.
    pub fn withdraw(&mut self, position: f64, displacement: f64, energy_j: f64) -> f64 {
        let Some(k) = self.bin(position) else {
            return 0.0;
        };
        let energy_j = energy_j.max(0.0);
        let held = &mut self.bins[k][usize::from(displacement <= 0.0)];
        let taken = held.min(energy_j);
        *held -= taken;
        self.owed[k][usize::from(displacement > 0.0)] += energy_j - taken;
        taken
    }

    /// On a closed path (the exercise ends at rest where it began): what the limb gave back
    /// before the device put it in, matched against the deposits left at the same positions
    /// moving the other way, J — energy it had been given before the exercise and was given
    /// again before the end.
    pub fn closing_return_j(&self) -> f64 {
        self.owed
            .iter()
            .zip(self.bins.iter())
            .map(|(owed, held)| owed[0].min(held[1]) + owed[1].min(held[0]))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn gives_back_at_the_same_position_moving_the_other_way_only() {
        let mut bank = EnergyBank::new(BIN_RAD);
        bank.deposit(0.1, 0.001, 1.0);
        // Same direction: nothing (a push along the device's own earlier push is new work).
        assert_abs_diff_eq!(bank.withdraw(0.1, 0.001, 1.0), 0.0, epsilon = 1e-12);
        // Elsewhere: nothing.
        assert_abs_diff_eq!(bank.withdraw(0.2, -0.001, 1.0), 0.0, epsilon = 1e-12);
        // Back through it: what was put in, and no more.
        assert_abs_diff_eq!(bank.withdraw(0.1, -0.001, 0.4), 0.4, epsilon = 1e-12);
        assert_abs_diff_eq!(bank.withdraw(0.1, -0.001, 1.0), 0.6, epsilon = 1e-12);
        assert_abs_diff_eq!(bank.withdraw(0.1, -0.001, 1.0), 0.0, epsilon = 1e-12);
        // Given back first, put back later (the path closes): matched at the end.
        let mut lowered = EnergyBank::new(BIN_RAD);
        assert_abs_diff_eq!(lowered.withdraw(0.3, -0.001, 0.7), 0.0, epsilon = 1e-12);
        lowered.deposit(0.3, 0.001, 0.5);
        assert_abs_diff_eq!(lowered.closing_return_j(), 0.5, epsilon = 1e-12);
    }

    #[test]
    fn positions_beyond_the_bins_share_the_end_bins() {
        let mut bank = EnergyBank::new(BIN_M);
        bank.deposit(0.0, 1.0, 0.0);
        bank.deposit(1.0, 1.0, 0.5);
        assert_abs_diff_eq!(bank.withdraw(2.0, -1.0, 1.0), 0.5, epsilon = 1e-12);
        assert_abs_diff_eq!(bank.withdraw(f64::NAN, -1.0, 1.0), 0.0, epsilon = 1e-12);
    }
}
