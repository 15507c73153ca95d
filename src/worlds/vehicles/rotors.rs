//! Rotor response shared by the 3D vehicles: instantaneous or rate-limited (the Unity ML-Agents study's
//! "instantaneous" and "delayed" models).

use crate::config::RotorResponse;

/// The speed a rotor runs at over the next control step, given its `current` speed, the
/// `command`ed one and the largest change allowed per control step `max_change` (same units).
/// `Instant` returns the command; `RateLimited` moves towards it by at most `max_change`.
pub fn next_speed(response: RotorResponse, current: f32, command: f32, max_change: f32) -> f32 {
    match response {
        RotorResponse::Instant => command,
        RotorResponse::RateLimited => command.clamp(current - max_change, current + max_change),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limit_clamps_both_ways_and_instant_passes_through() {
        let r = RotorResponse::RateLimited;
        assert_eq!(next_speed(r, 100.0, 200.0, 10.0), 110.0);
        assert_eq!(next_speed(r, 100.0, 0.0, 10.0), 90.0);
        assert_eq!(next_speed(r, 100.0, 105.0, 10.0), 105.0);
        assert_eq!(next_speed(RotorResponse::Instant, 100.0, 0.0, 10.0), 0.0);
    }
}
