//! `[dsh]`: the planner's parameters.

use serde::{Deserialize, Serialize};

/// The `[dsh]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DshTable {
    /// Profile when `--profile` is not given.
    pub profile: dsh::Profile,
    /// Activation range `R` (m), eq. 1.
    pub activation_range_m: f64,
    /// Step size `delta` (m/s per segment), eq. 3-9.
    pub step_dv_mps: f64,
    /// Step-Sigmoid steepness `k_s` (1/m), eq. 10-13.
    pub step_sigmoid_k_per_m: f64,
    /// Single-Sigmoid steepness `k` (1/m) at `single_sigmoid_ref_length_m`, eq. 14-17.
    pub single_sigmoid_k_per_m: f64,
    /// Approach length (m) at which `single_sigmoid_k_per_m` applies.
    pub single_sigmoid_ref_length_m: f64,
    /// Re-plan threshold on BOQ/FOQ moves (m).
    pub replan_position_m: f64,
    /// Re-plan threshold on queue-speed changes (m/s).
    pub replan_speed_mps: f64,
    /// Delay compensation on or off.
    pub delay_compensation: bool,
    /// Fusion window (s).
    pub fusion_window_s: f64,
    /// Longest validity a report is believed for (s).
    pub max_validity_s: f64,
    /// Reports (per sender and queue) the planner holds at most.
    pub max_reports: usize,
}

impl Default for DshTable {
    fn default() -> Self {
        let p = dsh::DshParams::default();
        Self {
            profile: dsh::Profile::SingleSigmoid,
            activation_range_m: p.activation_range_m,
            step_dv_mps: p.profile.step_dv_mps,
            step_sigmoid_k_per_m: p.profile.step_sigmoid_k_per_m,
            single_sigmoid_k_per_m: p.profile.single_sigmoid_k_per_m,
            single_sigmoid_ref_length_m: p.profile.single_sigmoid_ref_length_m,
            replan_position_m: p.replan_position_m,
            replan_speed_mps: p.replan_speed_mps,
            delay_compensation: p.delay_compensation,
            fusion_window_s: p.fusion_window_s,
            max_validity_s: p.max_validity_s,
            max_reports: p.max_reports,
        }
    }
}

impl DshTable {
    /// The planner parameters.
    pub fn params(&self) -> dsh::DshParams {
        dsh::DshParams {
            activation_range_m: self.activation_range_m,
            profile: dsh::ProfileParams {
                step_dv_mps: self.step_dv_mps,
                step_sigmoid_k_per_m: self.step_sigmoid_k_per_m,
                single_sigmoid_k_per_m: self.single_sigmoid_k_per_m,
                single_sigmoid_ref_length_m: self.single_sigmoid_ref_length_m,
            },
            replan_position_m: self.replan_position_m,
            replan_speed_mps: self.replan_speed_mps,
            delay_compensation: self.delay_compensation,
            fusion_window_s: self.fusion_window_s,
            max_validity_s: self.max_validity_s,
            max_reports: self.max_reports,
        }
    }
}
