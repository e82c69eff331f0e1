//! The immutable model: configuration, softmax code and flat parameters; and the adaptive
//! variables `A` of a set of sequences.

use crate::config::{ALayout, ConfigError, Layout, NetworkConfig};
use pvrnn_core::rng::{fill_uniform, SeededRng};
use pvrnn_core::{Real, SoftmaxCode};

/// A PV-RNN: configuration, output code and parameters (weights and biases).
#[derive(Clone, Debug, PartialEq)]
pub struct Network<T> {
    config: NetworkConfig,
    code: SoftmaxCode,
    layout: Layout,
    params: Vec<T>,
}

/// Adaptive variables `a_mu`, `a_sigma` for `B` sequences of `T` steps (spec section 3).
#[derive(Clone, Debug, PartialEq)]
pub struct AVars<T> {
    /// Offsets per layer.
    pub layout: ALayout,
    /// Values; layer `k` is a `2 z_k x (T*B)` column-major block, column `t*B + b`.
    pub data: Vec<T>,
}

impl<T: Real> AVars<T> {
    /// Zeroed adaptive variables.
    pub fn zeros(config: &NetworkConfig, seqs: usize, steps: usize) -> Self {
        let layout = ALayout::new(config, seqs, steps);
        let data = vec![T::zero(); layout.len];
        Self { layout, data }
    }

    /// Spec initialisation: U(-1/sqrt(z_k), 1/sqrt(z_k)).
    pub fn init(&mut self, config: &NetworkConfig, rng: &mut SeededRng) {
        for (k, l) in config.layers.iter().enumerate() {
            let off = self.layout.offsets[k];
            let n = 2 * l.z * self.layout.steps * self.layout.seqs;
            fill_uniform(rng, 1.0 / (l.z as f64).sqrt(), &mut self.data[off..off + n]);
        }
    }

    /// `(a_mu, a_sigma)` of layer `k` for sequence `b`, step `t` (0-based).
    pub fn at(&self, config: &NetworkConfig, k: usize, t: usize, b: usize) -> (&[T], &[T]) {
        let z = config.layers[k].z;
        let col = t * self.layout.seqs + b;
        let o = self.layout.offsets[k] + col * 2 * z;
        (&self.data[o..o + z], &self.data[o + z..o + 2 * z])
    }

    /// Converts the scalar type.
    pub fn cast<U: Real>(&self) -> AVars<U> {
        AVars {
            layout: self.layout.clone(),
            data: self.data.iter().map(|&x| U::of(x.to_f64_exact())).collect(),
        }
    }
}

impl<T: Real> Network<T> {
    /// A zero-parameter network; call [`Network::init`] to initialise.
    pub fn zeros(config: NetworkConfig, code: SoftmaxCode) -> Result<Self, ConfigError> {
        config.validate()?;
        let layout = Layout::new(&config, code.n_units());
        let params = vec![T::zero(); layout.len];
        Ok(Self {
            config,
            code,
            layout,
            params,
        })
    }

    /// A network from its parts: validates `config` and checks that `params` has the
    /// length of the layout of `config` and `code`.
    pub fn from_parts(
        config: NetworkConfig,
        code: SoftmaxCode,
        params: Vec<T>,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        let layout = Layout::new(&config, code.n_units());
        if params.len() != layout.len {
            return Err(ConfigError {
                key: "params".into(),
                value: format!("{} values, the layout has {}", params.len(), layout.len),
                why: "the length must equal the layout's parameter count",
            });
        }
        Ok(Self {
            config,
            code,
            layout,
            params,
        })
    }

    /// The parts [`Network::from_parts`] takes, moved out.
    pub fn into_parts(self) -> (NetworkConfig, SoftmaxCode, Vec<T>) {
        (self.config, self.code, self.params)
    }

    /// A network initialised as the spec says from `rng`.
    pub fn new(
        config: NetworkConfig,
        code: SoftmaxCode,
        rng: &mut SeededRng,
    ) -> Result<Self, ConfigError> {
        let mut n = Self::zeros(config, code)?;
        n.init(rng);
        Ok(n)
    }

    /// Spec initialisation: weights U(-b, b), b = sqrt(3) gain / sqrt(fan_in), gain 5/3 for the
    /// mean heads (tanh) and 1 elsewhere, each sub-matrix with its own fan-in; biases
    /// U(-1/sqrt(n), 1/sqrt(n)) with n the bias's own length.
    pub fn init(&mut self, rng: &mut SeededRng) {
        let s3 = 3f64.sqrt();
        let cfg = self.config.clone();
        let nl = cfg.layers.len();
        for (k, l) in cfg.layers.iter().enumerate() {
            let ll = self.layout.layers[k].clone();
            let d = l.d;
            // W_in column blocks: [d_k | z_k | d_{k-1} | d_{k+1}], each with its own fan-in.
            let mut col = 0;
            let mut blocks = vec![l.d, l.z];
            if k > 0 {
                blocks.push(cfg.layers[k - 1].d);
            }
            if k + 1 < nl {
                blocks.push(cfg.layers[k + 1].d);
            }
            for fan in blocks {
                let o = ll.w_in + col * d;
                fill_uniform(
                    rng,
                    s3 / (fan as f64).sqrt(),
                    &mut self.params[o..o + fan * d],
                );
                col += fan;
            }
            let bh = 1.0 / (d as f64).sqrt();
            fill_uniform(rng, bh, &mut self.params[ll.b_h..ll.b_h + d]);
            // W_head is 4z x d column-major: draw row by row so each head has its own gain.
            let z = l.z;
            for head in 0..4 {
                let gain = if head % 2 == 0 { 5.0 / 3.0 } else { 1.0 };
                let b = s3 * gain / (d as f64).sqrt();
                for r in 0..z {
                    for c in 0..d {
                        let mut v = [T::zero()];
                        fill_uniform(rng, b, &mut v);
                        self.params[ll.w_head + (head * z + r) + c * 4 * z] = v[0];
                    }
                }
                let o = ll.b_head + head * z;
                fill_uniform(rng, 1.0 / (z as f64).sqrt(), &mut self.params[o..o + z]);
            }
        }
        let d0 = cfg.layers[0].d;
        let n_out = self.layout.n_out;
        let wo = self.layout.w_out;
        fill_uniform(
            rng,
            s3 / (d0 as f64).sqrt(),
            &mut self.params[wo..wo + n_out * d0],
        );
        for j in 0..self.code.n_joints() {
            let g = self.code.group(j);
            let b = 1.0 / (g.len() as f64).sqrt();
            let o = self.layout.b_out;
            fill_uniform(rng, b, &mut self.params[o + g.start..o + g.end]);
        }
    }

    /// Converts the scalar type (e.g. an f32 model to f64 for a gradient check).
    pub fn cast<U: Real>(&self) -> Network<U> {
        Network {
            config: self.config.clone(),
            code: self.code.clone(),
            layout: self.layout.clone(),
            params: self
                .params
                .iter()
                .map(|&x| U::of(x.to_f64_exact()))
                .collect(),
        }
    }

    /// Number of layers.
    pub fn n_layers(&self) -> usize {
        self.config.layers.len()
    }

    /// Sets the meta-prior `w` of every layer (error regression runs with its own `w`); the
    /// network is unchanged when the new configuration does not validate.
    pub fn set_w(&mut self, w: f64) -> Result<(), ConfigError> {
        let mut config = self.config.clone();
        config.layers.iter_mut().for_each(|l| l.w = w);
        config.validate()?;
        self.config = config;
        Ok(())
    }

    /// Layer configuration and model variant, bottom layer first.
    pub fn config(&self) -> &NetworkConfig {
        &self.config
    }

    /// The per-joint softmax output code.
    pub fn code(&self) -> &SoftmaxCode {
        &self.code
    }

    /// Offsets of the parameter blocks.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// All weights and biases, laid out by [`Network::layout`].
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// The parameters, writable; a slice, so their number stays the layout's.
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pvrnn_core::rng_from_seed;

    #[test]
    fn from_parts_checks_the_parameter_count() {
        let mut rng = rng_from_seed(1);
        let net = Network::<f32>::new(
            NetworkConfig::paper(0.01),
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        let (config, code, params) = net.clone().into_parts();
        let n = params.len();
        assert_eq!(
            Network::from_parts(config.clone(), code.clone(), params).unwrap(),
            net
        );
        let e = Network::from_parts(config, code, vec![0f32; n - 1]).unwrap_err();
        assert_eq!(e.key, "params");
        assert_eq!(e.value, format!("{} values, the layout has {n}", n - 1));
    }

    #[test]
    fn set_w_validates_and_keeps_the_network_on_error() {
        let mut rng = rng_from_seed(1);
        let mut net = Network::<f32>::new(
            NetworkConfig::paper(0.01),
            SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
            &mut rng,
        )
        .unwrap();
        net.set_w(1e-5).unwrap();
        assert!(net.config().layers.iter().all(|l| l.w == 1e-5));
        let before = net.clone();
        assert_eq!(net.set_w(f64::NAN).unwrap_err().key, "layers[0].w");
        assert_eq!(net, before);
    }
}
