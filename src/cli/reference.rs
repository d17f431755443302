//! `compare --reference`: the reference run's positions, frame by frame, handed from its thread to the
//! variants' threads as it goes, and the variants' distance from it.
//!
//! ```text
//! e_i(f)   = |x_i(f) - x_ref,i(f)|                  m, node i at frame f
//! max(f)   = max_i e_i(f)                           (NaN when a position is not finite)
//! rms(f)   = sqrt( sum_i e_i(f)^2 / n )
//! ```
//!
//! The reference runs beside the variants; a variant that reaches frame f before the reference waits for
//! it. Every frame the reference makes is kept until the comparison ends (24 bytes per node per frame).

use glam::DVec3;
use std::sync::{Arc, Condvar, Mutex};

/// The reference's frames as they come.
#[derive(Default)]
pub struct ReferenceFrames {
    state: Mutex<(Vec<Arc<Vec<DVec3>>>, bool)>,
    ready: Condvar,
}

impl ReferenceFrames {
    /// Adds the next frame's positions.
    pub fn push(&self, x: &[DVec3]) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.0.push(Arc::new(x.to_vec()));
        self.ready.notify_all();
    }

    /// No more frames will come (the reference finished, stopped or failed).
    pub fn finish(&self) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.1 = true;
        self.ready.notify_all();
    }

    /// Frame `frame`'s positions, waiting for them; `None` when the reference ended before it.
    pub fn wait(&self, frame: u64) -> Option<Arc<Vec<DVec3>>> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(x) = s.0.get(frame as usize) {
                return Some(x.clone());
            }
            if s.1 {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// Finishes the frames when dropped: a reference thread that fails or panics never leaves a variant
/// waiting.
pub struct FinishOnDrop<'a>(pub &'a ReferenceFrames);

impl Drop for FinishOnDrop<'_> {
    fn drop(&mut self) {
        self.0.finish();
    }
}

/// The distance of each node from the reference's, m, and their largest and root-mean-square (NaN wins the
/// largest).
pub fn distances(x: &[DVec3], reference: &[DVec3]) -> (Vec<f64>, f64, f64) {
    let e: Vec<f64> = x.iter().zip(reference).map(|(a, b)| a.distance(*b)).collect();
    let max = e.iter().fold(0.0f64, |m, &d| if d.is_nan() || m.is_nan() { f64::NAN } else { m.max(d) });
    let rms = (e.iter().map(|d| d * d).sum::<f64>() / e.len().max(1) as f64).sqrt();
    (e, max, rms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_per_node_with_their_max_and_rms() {
        let x = [DVec3::ZERO, DVec3::new(3.0, 4.0, 0.0)];
        let r = [DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO];
        let (e, max, rms) = distances(&x, &r);
        assert_eq!(e, [1.0, 5.0]);
        assert_eq!(max, 5.0);
        assert!((rms - 13.0f64.sqrt()).abs() < 1e-15);
        let (_, max, _) = distances(&[DVec3::splat(f64::NAN)], &[DVec3::ZERO]);
        assert!(max.is_nan());
    }

    #[test]
    fn a_waiting_variant_gets_each_frame_or_none_once_the_reference_ends() {
        let frames = ReferenceFrames::default();
        std::thread::scope(|s| {
            let waiter = s.spawn(|| (frames.wait(1).map(|x| x[0]), frames.wait(2)));
            frames.push(&[DVec3::ZERO]);
            frames.push(&[DVec3::ONE]);
            drop(FinishOnDrop(&frames));
            assert_eq!(waiter.join().unwrap(), (Some(DVec3::ONE), None));
        });
    }
}
