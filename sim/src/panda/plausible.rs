//! Physical limits of a scene: finite numbers that no Panda cell could have (a wall 1 km
//! away, a 10^6 N hand, a week-long move) are refused with the key named, before a run
//! turns them into a robot that cannot reach its target or an operator no one could be.

use super::scene::PandaScene;

/// The Panda's shoulder (joint 2) above the base [m] (franka_description).
const SHOULDER: [f64; 3] = [0.0, 0.0, 0.333];
/// The farthest TCP from the shoulder [m]: the Panda's 855 mm reach plus the hand's TCP
/// offset, rounded up.
const REACH: f64 = 0.96;
/// The longest move or dwell of a scripted operator [s].
const LONGEST_MOTION: f64 = 600.0;

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

fn within(key: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), String> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(format!("{key} {v} is outside [{lo}, {hi}] {unit}"))
    }
}

fn near(key: &str, p: [f64; 3], r: f64) -> Result<(), String> {
    if p.iter().all(|c| c.abs() <= r) {
        Ok(())
    } else {
        Err(format!("{key} {p:?} is more than {r} m from the robot's base"))
    }
}

/// Refuses what no real cell could be; `PandaScene::check` has already checked the
/// scene's consistency (walls ordered, waypoints inside them).
pub fn check(s: &PandaScene) -> Result<(), String> {
    let (lo, hi) = (s.walls.min, s.walls.max);
    for corner in 0..8 {
        let p = [0, 1, 2].map(|i| if corner >> i & 1 == 0 { lo[i] } else { hi[i] });
        if distance(p, SHOULDER) > REACH {
            return Err(format!("walls: the corner {p:?} is {:.2} m from the Panda's shoulder, beyond its reach ({REACH} m)", distance(p, SHOULDER)));
        }
    }
    if lo[2] < 0.0 {
        return Err(format!("walls.min z {} is below the robot's base plate", lo[2]));
    }
    for (i, c) in s.payload.com.iter().enumerate() {
        within(&format!("payload.com[{i}]"), *c, -0.3, 0.3, "m")?;
    }
    if let Some(tip) = s.tool.tip {
        near("tool.tip", tip, 0.5)?;
    }
    for (i, wp) in s.human.waypoints.iter().enumerate() {
        within(&format!("human.waypoints[{i}].move_time"), wp.move_time, 0.0, LONGEST_MOTION, "s")?;
        within(&format!("human.waypoints[{i}].dwell"), wp.dwell, 0.0, LONGEST_MOTION, "s")?;
    }
    if let Some(r) = s.controller.setpoint_rate_limit {
        // Up to 1 m a control period: 6 m/s at 6 Hz, beyond any hand-guided move.
        within("controller.setpoint_rate_limit", r, 1e-4, 1.0, "m per control period")?;
    }
    if let Some(d) = s.controller.learned_damping_max {
        let b = qlmpvic_control::ControllerConfig::default().damping_bounds;
        qlmpvic_control::QlmpcConfig::check_learned_damping_max(d, b).map_err(|e| format!("controller.learned_damping_max {e}"))?;
    }
    if let Some(n) = s.controller.cem_iterations {
        within("controller.cem_iterations", n as f64, 1.0, 20.0, "iterations")?;
    }
    if let Some(k) = s.human.stiffness {
        within("human.stiffness", k, 10.0, 1e5, "N/m")?;
    }
    if let Some(f) = s.human.max_force {
        within("human.max_force", f, 1.0, 200.0, "N")?;
    }
    if let Some(t) = s.human.aim_time {
        within("human.aim_time", t, 0.01, 30.0, "s")?;
    }
    if let Some(p) = &s.panel {
        near("panel.top_centre", p.top_centre, 1.2)?;
        for (i, d) in p.size.iter().enumerate() {
            within(&format!("panel.size[{i}]"), *d, 1e-3, 2.0, "m")?;
        }
    }
    if let Some(seam) = &s.seam {
        within("seam.nominal_speed", seam.nominal_speed, 1e-3, 1.0, "m/s")?;
    }
    if let Some(sh) = &s.shaft {
        near("shaft.base", sh.base, 1.2)?;
        within("shaft.diameter", sh.diameter, 1e-3, 0.1, "m")?;
        within("shaft.length", sh.length, 1e-3, 0.5, "m")?;
        within("shaft.collar_diameter", sh.collar_diameter, 1e-3, 0.3, "m")?;
        within("shaft.collar_height", sh.collar_height, 1e-4, 0.3, "m")?;
    }
    if let Some(d) = &s.defaults {
        within("defaults.seconds", d.seconds, 0.1, 1e5, "s")?;
        within("defaults.pretrain_seconds", d.pretrain_seconds, 0.0, 1e5, "s")?;
    }
    for (i, c) in s.cameras.iter().enumerate() {
        let view = distance(c.eye, c.target);
        if !(1e-3..=50.0).contains(&view) {
            return Err(format!("camera[{i}]: eye and target are {view} m apart, outside [0.001, 50] m"));
        }
        near(&format!("camera[{i}].eye"), c.eye, 50.0)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lift() -> String {
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/scenes/lift.toml")).unwrap()
    }

    #[test]
    fn absurd_but_finite_values_are_refused_naming_the_key() {
        for (from, to, key) in [
            ("max = [0.60, 0.30, 0.70]", "max = [0.60, 0.30, 1000.0]", "walls"),
            ("com = [0.0, 0.0, 0.0]", "com = [0.0, 0.0, 50.0]", "payload.com[2]"),
            ("move_time = 2.5", "move_time = 1e9", "move_time"),
            ("eye = [1.95, -1.75, 1.40]", "eye = [0.40, 0.20, 0.55]", "camera"),
        ] {
            let text = lift().replacen(from, to, 1);
            assert_ne!(text, lift(), "{from} not in lift.toml");
            let e = PandaScene::parse(&text).unwrap_err();
            assert!(e.contains(key), "{to}: {e}");
        }
        assert!(PandaScene::parse(&lift()).is_ok());
    }
}
