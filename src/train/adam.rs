//! Adam (spec §6: β1 0.9, β2 0.999, ε 1e-8) over every tensor of a model, with step decay.

use crate::net::Model;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Adam's hyper-parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// Base learning rate.
    pub lr: f32,
    /// β1.
    pub beta1: f32,
    /// β2.
    pub beta2: f32,
    /// ε.
    pub eps: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            lr: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Step decay: the rate is halved at each listed epoch (the paper: 300, 700, 800, 900).
pub fn step_decay(base: f32, epoch: usize, halve_at: &[usize]) -> f32 {
    base * 0.5f32.powi(halve_at.iter().filter(|&&e| epoch >= e).count() as i32)
}

/// Linear warm-up: the rate at step `step` (from 0) of a stage ramps from `lr / warmup` to
/// `lr` over the first `warmup` steps (0: none).
pub fn warmup(lr: f32, step: u64, warmup: usize) -> f32 {
    if warmup == 0 {
        lr
    } else {
        lr * ((step + 1) as f32 / warmup as f32).min(1.0)
    }
}

/// First and second moments of every tensor, and the step count.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct AdamState {
    /// Steps taken.
    pub step: u64,
    /// First moments by tensor name.
    pub m: BTreeMap<String, Vec<f32>>,
    /// Second moments by tensor name.
    pub v: BTreeMap<String, Vec<f32>>,
}

impl AdamState {
    /// Zero moments for `model`.
    pub fn new(model: &Model) -> Self {
        let zeros: BTreeMap<String, Vec<f32>> = model
            .tensors()
            .iter()
            .map(|(k, t)| (k.clone(), vec![0.0; t.len()]))
            .collect();
        Self {
            step: 0,
            m: zeros.clone(),
            v: zeros,
        }
    }

    /// One update of every tensor that has a gradient, at learning rate `lr`.
    pub fn update(
        &mut self,
        model: &mut Model,
        grads: &BTreeMap<String, Vec<f32>>,
        cfg: &AdamConfig,
        lr: f32,
    ) {
        self.step += 1;
        let t = self.step as i32;
        let c1 = 1.0 - cfg.beta1.powi(t);
        let c2 = 1.0 - cfg.beta2.powi(t);
        for (name, g) in grads {
            let w = model.get_mut(name);
            let m = self.m.get_mut(name).expect("moment for every tensor");
            let v = self.v.get_mut(name).expect("moment for every tensor");
            for i in 0..g.len() {
                m[i] = cfg.beta1 * m[i] + (1.0 - cfg.beta1) * g[i];
                v[i] = cfg.beta2 * v[i] + (1.0 - cfg.beta2) * g[i] * g[i];
                let mh = m[i] / c1;
                let vh = v[i] / c2;
                w[i] -= lr * mh / (vh.sqrt() + cfg.eps);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::Config;

    #[test]
    fn first_step_moves_by_the_learning_rate() {
        let mut m = Model::init(Config::tiny(), 1).unwrap();
        let before = m.get("mn.gc0.b").to_vec();
        let mut st = AdamState::new(&m);
        let mut g = BTreeMap::new();
        g.insert("mn.gc0.b".to_string(), vec![0.5; before.len()]);
        st.update(&mut m, &g, &AdamConfig::default(), 0.01);
        // Bias-corrected first step: exactly lr · sign(g) (up to ε).
        for (a, b) in m.get("mn.gc0.b").iter().zip(&before) {
            assert!((b - a - 0.01).abs() < 1e-6);
        }
        assert_eq!(step_decay(0.01, 750, &[300, 700, 800]), 0.0025);
        assert_eq!(warmup(0.01, 0, 4), 0.0025);
        assert_eq!(warmup(0.01, 3, 4), 0.01);
        assert_eq!(warmup(0.01, 9, 4), 0.01);
        assert_eq!(warmup(0.01, 0, 0), 0.01);
    }
}
