//! The transition measures of the simulation study and the protocol (spec section 8): the
//! nearest-primitive class of a posture, whether and when a run switches to its evidence, and
//! how well the output tracks the evidence.

/// Steps at the end of a run over which the posture class is taken (majority vote).
pub const TAIL_STEPS: usize = 20;
/// Consecutive steps of the evidence's class that count as a switch.
pub const SWITCH_RUN: usize = 10;

/// Nearest-primitive classifier of a posture: for each primitive (row-major `T x J`), the minimum
/// over its phases of the mean squared distance to `theta`; returns the argmin (first on a tie).
pub fn nearest_primitive(theta: &[f64], primitives: &[&[f64]]) -> usize {
    let j = theta.len();
    let mut best = (0, f64::INFINITY);
    for (p, prim) in primitives.iter().enumerate() {
        let dist = prim
            .chunks_exact(j)
            .map(|row| {
                row.iter()
                    .zip(theta)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    / j as f64
            })
            .fold(f64::INFINITY, f64::min);
        if dist < best.1 {
            best = (p, dist);
        }
    }
    best.0
}

/// The outcome of one run against its evidence `target`, from the per-step classes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// Whether the class equals the target in the majority of the last [`TAIL_STEPS`] steps.
    pub matched: bool,
    /// The first step (1-based network step `n`) from which the class equals the target for
    /// [`SWITCH_RUN`] consecutive steps; `None` if it never does.
    pub switch_step: Option<usize>,
}

/// Evaluates per-step classes against `target` (see [`Transition`]).
pub fn transition(classes: &[usize], target: usize) -> Transition {
    let tail = &classes[classes.len().saturating_sub(TAIL_STEPS)..];
    let hits = tail.iter().filter(|&&c| c == target).count();
    let mut run = 0;
    let mut switch_step = None;
    for (t, &c) in classes.iter().enumerate() {
        run = if c == target { run + 1 } else { 0 };
        if run == SWITCH_RUN {
            switch_step = Some(t + 2 - SWITCH_RUN);
            break;
        }
    }
    Transition {
        matched: !tail.is_empty() && 2 * hits > tail.len(),
        switch_step,
    }
}

/// Mean over the last `tail` steps and the `j` joints of `(theta_net(n) - P[(n-1) % T])^2`: how
/// well the output predicts the looped evidence `P` (`T x j`) played back as in `studies::simulate::simulate_run`.
pub fn tracking_mse(theta: &[f64], evidence: &[f64], j: usize, tail: usize) -> f64 {
    let steps = theta.len() / j;
    let t_len = evidence.len() / j;
    let from = steps.saturating_sub(tail);
    let sum: f64 = (from..steps)
        .map(|i| {
            let k = i % t_len;
            theta[i * j..(i + 1) * j]
                .iter()
                .zip(&evidence[k * j..(k + 1) * j])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        })
        .sum();
    sum / ((steps - from).max(1) * j) as f64
}

/// The median of `v` (sorted in place); `None` when empty.
pub fn median(v: &mut [usize]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2] as f64
    } else {
        (v[n / 2 - 1] + v[n / 2]) as f64 / 2.0
    })
}

/// The measures of one run against its evidence class `target` with a preroll.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunMeasures {
    /// Fraction of all steps whose class is the target.
    pub p_i: f64,
    /// Fraction of the steps after the preroll (`n > preroll`) whose class is the target.
    pub p_i_after: f64,
    /// Majority of the last [`TAIL_STEPS`] steps classed as the target.
    pub matched: bool,
    /// The switch step `n` (1-based, absolute), searched from the first step after the preroll.
    pub switch_step: Option<usize>,
    /// Steps from the end of the preroll to the switch: `switch_step - preroll`.
    pub latency: Option<usize>,
}

/// Evaluates per-step classes against `target` with a preroll: the transition
/// ([`transition`]) of the steps after the preroll, p(I) over all steps and after the preroll.
pub fn measure(classes: &[usize], target: usize, preroll: usize) -> RunMeasures {
    let frac = |c: &[usize]| {
        if c.is_empty() {
            f64::NAN
        } else {
            c.iter().filter(|&&x| x == target).count() as f64 / c.len() as f64
        }
    };
    let after = &classes[preroll.min(classes.len())..];
    let tr = transition(after, target);
    RunMeasures {
        p_i: frac(classes),
        p_i_after: frac(after),
        matched: tr.matched,
        switch_step: tr.switch_step.map(|s| s + preroll),
        latency: tr.switch_step,
    }
}
