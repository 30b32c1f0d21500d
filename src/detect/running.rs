//! Running moments with a bounded memory: a plain average for the first `memory` values,
//! then an exponentially weighted one with that time constant (so a detector's reference
//! follows slow changes of a healthy gyro, and a long recording does not freeze it).

/// Mean and mean square of a stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Running {
    memory: f64,
    n: f64,
    mean: f64,
    mean_sq: f64,
}

impl Running {
    /// Forgets with time constant `memory` values.
    pub fn new(memory: usize) -> Self {
        Running { memory: memory.max(1) as f64, n: 0.0, mean: 0.0, mean_sq: 0.0 }
    }

    /// Takes one value.
    pub fn push(&mut self, x: f64) {
        self.n += 1.0;
        let w = 1.0 / self.n.min(self.memory);
        self.mean += w * (x - self.mean);
        self.mean_sq += w * (x * x - self.mean_sq);
    }

    /// Values taken so far.
    pub fn count(&self) -> usize {
        self.n as usize
    }

    /// The mean.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// The mean square.
    pub fn mean_sq(&self) -> f64 {
        self.mean_sq
    }

    /// The variance about the mean (never negative).
    pub fn var(&self) -> f64 {
        (self.mean_sq - self.mean * self.mean).max(0.0)
    }
}

/// The last `len` values and their sum.
#[derive(Debug, Clone)]
pub struct Window {
    len: usize,
    buf: std::collections::VecDeque<f64>,
    sum: f64,
    sum_sq: f64,
    pushes: usize,
}

impl Window {
    /// A window of `len` values.
    pub fn new(len: usize) -> Self {
        Window { len: len.max(1), buf: Default::default(), sum: 0.0, sum_sq: 0.0, pushes: 0 }
    }

    /// Takes a value; returns the one that left, if any.
    pub fn push(&mut self, x: f64) -> Option<f64> {
        self.buf.push_back(x);
        self.sum += x;
        self.sum_sq += x * x;
        self.pushes += 1;
        // refresh the sums now and then: no drift of rounding errors over a day
        if self.pushes.is_multiple_of(4096) {
            self.sum = self.buf.iter().sum();
            self.sum_sq = self.buf.iter().map(|v| v * v).sum();
        }
        if self.buf.len() > self.len {
            let old = self.buf.pop_front().expect("non-empty");
            self.sum -= old;
            self.sum_sq -= old * old;
            return Some(old);
        }
        None
    }

    /// Whether it holds `len` values.
    pub fn is_full(&self) -> bool {
        self.buf.len() == self.len
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.buf.clear();
        self.sum = 0.0;
        self.sum_sq = 0.0;
    }

    /// Mean of the values held.
    pub fn mean(&self) -> f64 {
        self.sum / self.buf.len().max(1) as f64
    }

    /// Sample variance (ddof 1) of the values held.
    pub fn var(&self) -> f64 {
        let n = self.buf.len() as f64;
        if n < 2.0 {
            return f64::NAN;
        }
        ((self.sum_sq - self.sum * self.sum / n) / (n - 1.0)).max(0.0)
    }
}

/// The last `len` values and their median (a sorted copy kept beside the queue: `O(len)`
/// per value, cheap for the short windows of the detectors).
#[derive(Debug, Clone)]
pub struct MedianWindow {
    len: usize,
    queue: std::collections::VecDeque<f64>,
    sorted: Vec<f64>,
}

impl MedianWindow {
    /// A window of `len` values.
    pub fn new(len: usize) -> Self {
        let len = len.max(1);
        MedianWindow { len, queue: Default::default(), sorted: Vec::with_capacity(len + 1) }
    }

    /// Takes a (finite) value.
    pub fn push(&mut self, x: f64) {
        self.queue.push_back(x);
        let at = self.sorted.partition_point(|v| *v < x);
        self.sorted.insert(at, x);
        if self.queue.len() > self.len {
            let old = self.queue.pop_front().expect("non-empty");
            let at = self.sorted.partition_point(|v| *v < old);
            self.sorted.remove(at);
        }
    }

    /// Whether it holds `len` values.
    pub fn is_full(&self) -> bool {
        self.queue.len() == self.len
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.queue.clear();
        self.sorted.clear();
    }

    /// Median of the values held (NaN when empty).
    pub fn median(&self) -> f64 {
        let n = self.sorted.len();
        match n {
            0 => f64::NAN,
            _ if n % 2 == 1 => self.sorted[n / 2],
            _ => 0.5 * (self.sorted[n / 2 - 1] + self.sorted[n / 2]),
        }
    }
}

/// A delay line of `guard` samples in front of a reference: what a reference learns is at
/// least `guard` samples old, so a fault that starts now does not teach it at once.
#[derive(Debug, Clone)]
pub struct Delay {
    guard: usize,
    buf: std::collections::VecDeque<(f64, bool)>,
}

impl Delay {
    /// A delay of `guard` samples.
    pub fn new(guard: usize) -> Self {
        Delay { guard, buf: std::collections::VecDeque::with_capacity(guard + 1) }
    }

    /// Takes a value and whether it was healthy; returns the value that leaves the line
    /// if it was healthy (the one to learn from).
    pub fn push(&mut self, x: f64, healthy: bool) -> Option<f64> {
        self.buf.push_back((x, healthy));
        if self.buf.len() <= self.guard {
            return None;
        }
        let (v, ok) = self.buf.pop_front().expect("non-empty");
        ok.then_some(v)
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.buf.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_and_running_moments() {
        let mut w = Window::new(3);
        for x in [1.0, 2.0, 3.0, 4.0] {
            w.push(x);
        }
        assert!(w.is_full() && (w.mean() - 3.0).abs() < 1e-15 && (w.var() - 1.0).abs() < 1e-15);
        let mut r = Running::new(2);
        r.push(1.0);
        r.push(3.0);
        assert!((r.mean() - 2.0).abs() < 1e-15 && (r.var() - 1.0).abs() < 1e-15);
        r.push(3.0); // now exponential with weight 1/2
        assert!((r.mean() - 2.5).abs() < 1e-15);
        let mut m = MedianWindow::new(3);
        for x in [5.0, 1.0, 3.0, 3.0, 10.0, -1.0] {
            m.push(x);
        }
        // the last three: 3, 10, -1
        assert!(m.is_full() && m.median() == 3.0);
        m.push(2.0);
        assert_eq!(m.median(), 2.0);
    }
}
