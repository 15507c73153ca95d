//! Action spaces: what worlds take and policies produce. Sits below both, so neither imports the
//! other.

/// What kind of action a world takes. Actions travel as `f32` slices of length
/// [`ActionSpace::width`]: bits as 0/1, throttles as values, a discrete choice as its index.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionSpace {
    /// `n` independent on/off switches (Bernoulli policy).
    MultiBinary(usize),
    /// Continuous values, each clipped to `[low[i], high[i]]` (Gaussian policy).
    Box {
        /// Lower bounds.
        low: Vec<f32>,
        /// Upper bounds.
        high: Vec<f32>,
    },
    /// One of `n` choices (categorical policy).
    Discrete(usize),
}

impl ActionSpace {
    /// `n` continuous components, each in [−1, 1].
    pub fn unit_box(n: usize) -> ActionSpace {
        ActionSpace::Box {
            low: vec![-1.0; n],
            high: vec![1.0; n],
        }
    }

    /// Floats per action.
    pub fn width(&self) -> usize {
        match self {
            ActionSpace::MultiBinary(n) => *n,
            ActionSpace::Box { low, .. } => low.len(),
            ActionSpace::Discrete(_) => 1,
        }
    }
}
