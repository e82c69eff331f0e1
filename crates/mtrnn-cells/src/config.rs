//! Network configuration and the layout of the flat parameter vector.

use serde::{Deserialize, Serialize};

/// One MTRNN layer (spec section 3). Layers are listed bottom (Low) first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerConfig {
    /// Deterministic units `d_k`.
    pub d: usize,
    /// Stochastic units `z_k`.
    pub z: usize,
    /// Time constant `tau_k` (>= 1).
    pub tau: f64,
    /// Meta-prior `w_k` weighting this layer's KL.
    pub w: f64,
}

/// Where the prior `p(z_t | d_{t-1})` of the KL term takes its `d_{t-1}` (a model variant,
/// docs/fidelity.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PriorMode {
    /// The paper's Eqs. 4-5: prior and posterior on the same `d_{t-1}`, the posterior path.
    #[default]
    SamePath,
    /// NRL's `pvrnn`: the prior on a second chain from the zero state driven by prior samples
    /// (free-running), the KL between the two chains' distributions at each step.
    FreeRunning,
}

/// How the training gradient is computed (a model variant, docs/fidelity.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GradientMode {
    /// The exact gradient of the chosen model's loss (checked against finite differences).
    #[default]
    Exact,
    /// NRL's hand-written BPTT with its two deviations: the prior heads' gradient pushed into
    /// the posterior chain, and the inter-layer gradient through the receiving layer's own
    /// matrix (the paper's models were trained so).
    Nrl,
}

/// The whole network: its layers, bottom first, and the model variant. The output size comes
/// from the softmax code.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// Layers, bottom (Low, reads out to the joints) first.
    pub layers: Vec<LayerConfig>,
    /// Where the KL's prior is computed.
    pub prior: PriorMode,
    /// How the training gradient is computed.
    pub gradient: GradientMode,
}

/// The study's default ([`NetworkConfig::nrl`] with the moderate profile's `w`): the paper's
/// network as NRL computes it (docs/decisions.md). Missing keys of a `[network]` table take
/// their values from here.
impl Default for NetworkConfig {
    fn default() -> Self {
        Self::nrl(0.001)
    }
}

/// A configuration value out of range; names the key: the workspace's one shape of a config
/// error, [`hri_common::ConfigError`], re-exported (`mtrnn_cells::ConfigError`).
pub use hri_common::ConfigError;

/// Layers a network may have ([`NetworkConfig::validate`]); the workspace's stack array of
/// per-layer KL weights has this length.
pub const MAX_LAYERS: usize = 16;

impl NetworkConfig {
    /// The paper's network: Low 40 d / 4 z / tau 2, High 10 d / 1 z / tau 10, with meta-prior
    /// `w`, computed by the paper's equations (same-path prior, exact gradient).
    pub fn paper(w: f64) -> Self {
        Self {
            layers: vec![
                LayerConfig {
                    d: 40,
                    z: 4,
                    tau: 2.0,
                    w,
                },
                LayerConfig {
                    d: 10,
                    z: 1,
                    tau: 10.0,
                    w,
                },
            ],
            prior: PriorMode::SamePath,
            gradient: GradientMode::Exact,
        }
    }

    /// The paper's network as NRL's `pvrnn` computes it: [`NetworkConfig::paper`] with the
    /// free-running prior and NRL's gradient (docs/model.md).
    pub fn nrl(w: f64) -> Self {
        Self {
            prior: PriorMode::FreeRunning,
            gradient: GradientMode::Nrl,
            ..Self::paper(w)
        }
    }

    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |key: String, value: String, why| Err(ConfigError::new(key, value, why));
        if self.layers.is_empty() {
            return err("layers".into(), "[]".into(), "at least one layer is needed");
        }
        if self.layers.len() > MAX_LAYERS {
            return err(
                "layers".into(),
                format!("{} layers", self.layers.len()),
                "at most 16 layers (config::MAX_LAYERS)",
            );
        }
        for (k, l) in self.layers.iter().enumerate() {
            if l.d == 0 || l.d > 100_000 {
                return err(
                    format!("layers[{k}].d"),
                    l.d.to_string(),
                    "must be in 1..=100000",
                );
            }
            if l.z == 0 || l.z > 100_000 {
                return err(
                    format!("layers[{k}].z"),
                    l.z.to_string(),
                    "must be in 1..=100000",
                );
            }
            if !(l.tau.is_finite() && l.tau >= 1.0) {
                return err(
                    format!("layers[{k}].tau"),
                    l.tau.to_string(),
                    "must be finite and >= 1",
                );
            }
            if !(l.w.is_finite() && l.w >= 0.0) {
                return err(
                    format!("layers[{k}].w"),
                    l.w.to_string(),
                    "must be finite and >= 0",
                );
            }
        }
        Ok(())
    }

    /// `Z = sum_k z_k`, the KL normalisation.
    pub fn z_total(&self) -> usize {
        self.layers.iter().map(|l| l.z).sum()
    }

    /// Input width of layer `k`: `[d_k, z_k, d_{k-1}, d_{k+1}]`.
    pub fn in_dim(&self, k: usize) -> usize {
        let l = &self.layers;
        l[k].d
            + l[k].z
            + if k > 0 { l[k - 1].d } else { 0 }
            + if k + 1 < l.len() { l[k + 1].d } else { 0 }
    }
}

/// Offsets of one layer's blocks in the flat parameter vector (all column-major).
#[derive(Clone, Debug, PartialEq)]
pub struct LayerLayout {
    /// `W_in = [W_dd | W_zd | W_bu | W_td]`, `d x in`.
    pub w_in: usize,
    /// Input width `in`.
    pub in_dim: usize,
    /// `b_h`, length `d`.
    pub b_h: usize,
    /// `W_head = [W_mu^p; W_sigma^p; W_mu^q; W_sigma^q]`, `4z x d`.
    pub w_head: usize,
    /// `b_head = [b_mu^p; b_sigma^p; b_mu^q; b_sigma^q]`, length `4z`.
    pub b_head: usize,
}

/// Where every block lives in the flat parameter vector.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Per-layer blocks, bottom first.
    pub layers: Vec<LayerLayout>,
    /// Output weights `W_dx`, `n_out x d_0`.
    pub w_out: usize,
    /// Output bias `b_x`, length `n_out`.
    pub b_out: usize,
    /// Number of output units.
    pub n_out: usize,
    /// Total parameter count.
    pub len: usize,
}

impl Layout {
    /// Lays out the parameters of `config` with `n_out` output units.
    pub fn new(config: &NetworkConfig, n_out: usize) -> Self {
        let mut off = 0;
        let mut take = |n: usize| {
            let o = off;
            off += n;
            o
        };
        let layers = config
            .layers
            .iter()
            .enumerate()
            .map(|(k, l)| {
                let in_dim = config.in_dim(k);
                LayerLayout {
                    w_in: take(l.d * in_dim),
                    in_dim,
                    b_h: take(l.d),
                    w_head: take(4 * l.z * l.d),
                    b_head: take(4 * l.z),
                }
            })
            .collect();
        let d0 = config.layers[0].d;
        let w_out = take(n_out * d0);
        let b_out = take(n_out);
        Self {
            layers,
            w_out,
            b_out,
            n_out,
            len: off,
        }
    }
}

/// Offsets of the adaptive variables: per layer a `2z x (T*B)` block, column `t*B + b`,
/// rows `[a_mu; a_sigma]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ALayout {
    /// Block offset per layer.
    pub offsets: Vec<usize>,
    /// Steps `T`.
    pub steps: usize,
    /// Sequences `B`.
    pub seqs: usize,
    /// Total length.
    pub len: usize,
}

impl ALayout {
    /// Layout for `seqs` sequences of `steps` steps.
    pub fn new(config: &NetworkConfig, seqs: usize, steps: usize) -> Self {
        let mut offsets = Vec::new();
        let mut off = 0;
        for l in &config.layers {
            offsets.push(off);
            off += 2 * l.z * steps * seqs;
        }
        Self {
            offsets,
            steps,
            seqs,
            len: off,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_layout_sizes() {
        let c = NetworkConfig::paper(0.01);
        c.validate().unwrap();
        assert_eq!(c.in_dim(0), 40 + 4 + 10);
        assert_eq!(c.in_dim(1), 10 + 1 + 40);
        let l = Layout::new(&c, 286);
        let want = 40 * 54 + 40 + 16 * 40 + 16 + 10 * 51 + 10 + 4 * 10 + 4 + 286 * 40 + 286;
        assert_eq!(l.len, want);
        assert_eq!(c.z_total(), 5);
        assert_eq!(ALayout::new(&c, 3, 90).len, (8 + 2) * 270);
    }

    #[test]
    fn validation_names_the_key() {
        let mut c = NetworkConfig::paper(0.01);
        c.layers[1].tau = 0.5;
        assert_eq!(
            c.validate().unwrap_err(),
            ConfigError::new("layers[1].tau", 0.5, "must be finite and >= 1")
        );
        assert_eq!(
            c.validate().unwrap_err().to_string(),
            "`layers[1].tau` = 0.5: must be finite and >= 1"
        );
        c.layers[1].tau = 10.0;
        c.layers[0].w = f64::NAN;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("`layers[0].w` = NaN"));
        c.layers.clear();
        assert!(c.validate().is_err());
        c.layers = vec![NetworkConfig::paper(0.01).layers[0].clone(); 17];
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("at most 16 layers"));
    }

    #[test]
    fn unknown_keys_are_errors_and_missing_keys_keep_defaults() {
        let e = serde_json::from_str::<NetworkConfig>(
            r#"{"prior": "free-running", "gradiant": "nrl"}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown field `gradiant`"), "{e}");
        let e = serde_json::from_str::<NetworkConfig>(
            r#"{"layers": [{"d": 4, "z": 1, "tau": 2.0, "w": 0.1, "tua": 3.0}]}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown field `tua`"), "{e}");
        let c: NetworkConfig = serde_json::from_str(r#"{"gradient": "exact"}"#).unwrap();
        assert_eq!(c.layers, NetworkConfig::paper(0.001).layers);
        assert_eq!(
            (c.prior, c.gradient),
            (PriorMode::FreeRunning, GradientMode::Exact)
        );
        let e = serde_json::from_str::<NetworkConfig>(r#"{"prior": "free"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("same-path") && e.contains("free-running"), "{e}");
        let a: pvrnn_core::AdamConfig = serde_json::from_str(r#"{"alpha": 0.01}"#).unwrap();
        assert_eq!((a.alpha, a.eps), (0.01, 1e-20));
        assert!(serde_json::from_str::<pvrnn_core::AdamConfig>(r#"{"alpah": 0.1}"#).is_err());
    }
}
