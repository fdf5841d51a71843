//! Ring buffer of transitions (z_k, u_k, z_{k+1}) shared by the ensemble and the critic.

/// The model's history input at a state: [xdot, f_h] of the measurement one control
/// period before it (`EnsembleConfig::history`; ours). A state with none before it
/// (an episode's first) takes its own.
pub type History = [f64; 2];

/// The history that the state after `z` has.
pub fn history_of(z: &[f64; 3]) -> History {
    [z[0], z[2]]
}

/// The last acted-on state, the command applied at it and its history.
pub type Acted = ([f64; 3], [f64; 2], History);

/// Measurement `z` after `last` (`None` at an episode's start or after a rejected
/// measurement): z's history, and the transition it completes.
pub fn step_from(last: Option<Acted>, z: [f64; 3]) -> (History, Option<Transition>) {
    match last {
        Some((zp, u, h)) => (history_of(&zp), Some(Transition { z: zp, u, z_next: z, h })),
        None => (history_of(&z), None),
    }
}

/// A model input row [z, u, history]; a model without the history reads the first 5.
pub type ModelRow = [f64; 7];

/// The model row of state `z` with its history `h` under command `u`.
pub fn model_row(z: &[f64; 3], u: &[f64; 2], h: &History) -> ModelRow {
    [z[0], z[1], z[2], u[0], u[1], h[0], h[1]]
}

/// One control period of experience along one axis.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Transition {
    pub z: [f64; 3],
    pub u: [f64; 2],
    pub z_next: [f64; 3],
    /// The history at `z`.
    pub h: History,
}

impl Transition {
    /// Network input row [z, u, history].
    pub fn input(&self) -> ModelRow {
        model_row(&self.z, &self.u, &self.h)
    }
    /// Ensemble target delta z.
    pub fn delta(&self) -> [f64; 3] {
        [self.z_next[0] - self.z[0], self.z_next[1] - self.z[1], self.z_next[2] - self.z[2]]
    }
}

/// Fixed-capacity ring; index 0 is the oldest kept item.
#[derive(Clone, Debug, PartialEq)]
pub struct Ring<T> {
    items: Vec<T>,
    capacity: usize,
    head: usize,
}

impl<T: Clone> Ring<T> {
    pub fn new(capacity: usize) -> Self {
        Ring { items: Vec::with_capacity(capacity.min(1 << 16)), capacity: capacity.max(1), head: 0 }
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    pub fn push(&mut self, t: T) {
        if self.items.len() < self.capacity {
            self.items.push(t);
        } else {
            self.items[self.head] = t;
            self.head = (self.head + 1) % self.capacity;
        }
    }
    /// Item `i`, 0 the oldest.
    pub fn get(&self, i: usize) -> &T {
        &self.items[(self.head + i) % self.items.len()]
    }
    /// Item `i` counted from the newest (0 = newest).
    pub fn newest(&self, i: usize) -> &T {
        self.get(self.len() - 1 - i)
    }
    pub fn iter(&self) -> impl Iterator<Item = &T> {
        (0..self.len()).map(move |i| self.get(i))
    }
}

/// Minibatch indices (0 = oldest): the `recent` newest items always, the rest uniform.
pub fn minibatch(len: usize, batch: usize, recent: usize, rng: &mut crate::rng::Rng, out: &mut Vec<usize>) {
    out.clear();
    if len == 0 {
        return;
    }
    let batch = batch.max(1);
    for i in 0..recent.min(len).min(batch) {
        out.push(len - 1 - i);
    }
    while out.len() < batch {
        out.push(rng.below(len));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ring_keeps_the_newest() {
        let mut r = Ring::new(3);
        for i in 0..5 {
            r.push(i);
        }
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), vec![2, 3, 4]);
        assert_eq!(*r.newest(0), 4);
    }
}
