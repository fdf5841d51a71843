//! `qlmpvic compare --ablation`: Q-LMPVIC with each of its mechanisms beyond (or
//! against) the paper switched off or changed, on the same subjects and protocol as the
//! comparison, beside the fixed impedance. Writes DIR/ablation.json and DIR/ablation.md.

use qlmpvic_control::{ControllerKind, QlmpcConfig};
use qlmpvic_sim::criteria::criteria;
use serde_json::json;

use super::stats::{mean_std, paired_sign_flip};
use super::{measure, parallel_map, pretraining, subject_seed, CompareArgs};
use crate::output::write_atomic;
use crate::CliError;
use qlmpvic_sim::plant::Plant;

/// A variant: its name, what it changes, and the change.
pub struct Variant {
    pub name: &'static str,
    pub what: &'static str,
    pub tweak: fn(&mut QlmpcConfig),
}

/// The variants, the shipped controller first.
pub const VARIANTS: [Variant; 20] = [
    Variant { name: "as shipped", what: "every mechanism as in the defaults", tweak: |_| {} },
    Variant {
        name: "no lead bound",
        what: "max_lead_gain = inf: the learned lead is not bounded by 1.5 |f_h| / K",
        tweak: |c| c.max_lead_gain = f64::INFINITY,
    },
    Variant {
        name: "paper's damping range",
        what: "learned_damping_max unset: the learner chooses damping ratios in the saturation's [0.1, 5] and the floor may rise to 5",
        tweak: |c| c.learned_damping_max = None,
    },
    Variant { name: "no supervisor", what: "supervisor off: no damping floor after an observed oscillation", tweak: |c| c.supervisor.enabled = false },
    Variant {
        name: "linear actor damping",
        what: "actor_log_damping off: eq. 69-71's linear map of the damping output",
        tweak: |c| c.actor.log_damping = false,
    },
    Variant {
        name: "setpoint searched as the lead gain",
        what: "cem.lead_law on: the MPC holds one lead gain G of x + G f_h / K over the horizon instead of drawing the setpoint per step",
        tweak: |c| {
            c.cem.lead_law = true;
            c.cem.hold[0] = true;
        },
    },
    Variant {
        name: "model with history",
        what: "ensemble.history on: the model also reads xdot and f_h one control period back",
        tweak: |c| c.ensemble.history = true,
    },
    Variant {
        name: "optimistic search",
        what: "cem.optimism = 2: the MPC's stage cost less twice the ensemble's disagreement",
        tweak: |c| c.cem.optimism = 2.0,
    },
    Variant {
        name: "paper's ensemble width",
        what: "ensemble.width = 512: the model's members with the paper's 5 hidden layers of 512 units, not 256",
        tweak: |c| c.ensemble.width = 512,
    },
    Variant {
        name: "paper's CEM search",
        what: "damping drawn per step in linear units with the shared initial std (CemConfig::plain)",
        tweak: |c| c.cem = c.cem.plain(),
    },
    Variant {
        name: "rate limit 0.04 m",
        what: "the setpoint moves at most 0.04 m per period (0.24 m/s), for Q-LMPVIC only",
        tweak: |c| c.base.setpoint_rate_limit = 0.04,
    },
    Variant {
        name: "no structural bound",
        what: "force_sign_bound off: the setpoint may be put against the sensed force",
        tweak: |c| c.force_sign_bound = false,
    },
    Variant {
        name: "U-bar on the command",
        what: "lyapunov.bound_actor on: the executed setpoint and damping ratio within the learned U-bar where the ensemble's members agree",
        tweak: |c| c.lyapunov.bound_actor = [true; 2],
    },
    Variant {
        name: "U-bar on the damping ratio",
        what: "lyapunov.bound_actor.damping_ratio on: the executed damping ratio alone within the members' agreed U-bar",
        tweak: |c| c.lyapunov.bound_actor[1] = true,
    },
    Variant {
        name: "U-bar on the command, mean model",
        what: "lyapunov.bound_actor on, agreement off: the executed command within the U-bar of the members' mean",
        tweak: |c| {
            c.lyapunov.bound_actor = [true; 2];
            c.lyapunov.agreement = false;
        },
    },
    Variant {
        name: "damping ceiling with memory",
        what: "a new subject clears the floor; a ceiling on the damping ratio from 0.5 falls 0.995 a moving period, doubles at an oscillation and stays at least twice where one happened",
        tweak: |c| {
            let s = &mut c.supervisor;
            (s.episode_reset, s.ceiling_start, s.ceiling_decay, s.ceiling_raise, s.ceiling_memory) = (true, 0.5, 0.995, 2.0, 2.0);
        },
    },
    Variant { name: "no exploration", what: "exploration_std = 0", tweak: |c| c.exploration_std = [0.0; 2] },
    Variant {
        name: "no Lyapunov region",
        what: "lyapunov.region_force = 0: U-bar bounds the MPC's first input at every state, not only beyond 15 N",
        tweak: |c| c.lyapunov.region_force = 0.0,
    },
    Variant {
        name: "one-period Lie derivatives",
        what: "lyapunov.lie_periods = 1: eq. 11-13 over one control period instead of the MPC's 7",
        tweak: |c| c.lyapunov.lie_periods = 1,
    },
    Variant {
        name: "no wall brake",
        what: "wall_brake_periods = 0: no damping raised where the command would carry the arm through a wall",
        tweak: |c| c.wall_brake_periods = 0.0,
    },
];

/// Index of the fixed impedance among the ablation's contenders (after the variants).
const FIXED: usize = VARIANTS.len();

pub fn ablation(a: &CompareArgs, plant: &Plant) -> Result<(), CliError> {
    let n = a.subjects as usize;
    let contenders = VARIANTS.len() + 1;
    let walls = plant.walls();
    let jobs: Vec<(usize, usize)> = (0..n).flat_map(|s| (0..contenders).map(move |c| (s, c))).collect();
    // (effort, reversals per minute, wall violation) per job; NaN for a stopped run.
    let results = parallel_map(jobs.len(), a.jobs, "ablation", |k| {
        let (s, c) = jobs[k];
        let seed = subject_seed(a.seed, s);
        let subject = plant.draw(seed);
        let set = |cfg: &mut QlmpcConfig| cfg.apply(&a.set).expect("checked settings");
        let out = if c == FIXED {
            measure(plant, ControllerKind::Fixed, &set, subject, seed, seed, None, a.seconds)
        } else {
            let pre = pretraining(plant, seed, a.pretrain_seconds);
            let tweak = |cfg: &mut QlmpcConfig| {
                set(cfg);
                (VARIANTS[c].tweak)(cfg)
            };
            measure(plant, ControllerKind::Qlmpvic, &tweak, subject, seed, seed, pre, a.seconds)
        };
        match out {
            Ok(m) => {
                let cr = criteria(&m.trace, m.dt, walls);
                [cr.effort_rms_n, cr.stability_reversals * 60.0 / a.seconds, m.wall_violation_m]
            }
            Err(_) => [f64::NAN; 3],
        }
    });
    let of = |c: usize, i: usize| -> Vec<f64> { jobs.iter().zip(&results).filter(|((_, cc), _)| *cc == c).map(|(_, r)| r[i]).collect() };
    let fixed_effort = of(FIXED, 0);
    let (fixed_mean, _) = mean_std(&fixed_effort);
    let mut rows = Vec::new();
    let mut md = format!(
        "# Q-LMPVIC ablation\n\n{n} subjects on {}/{}, seed {}, {} s of pre-training with another subject, then {} s measured with learning on. \
         Effort is the human's RMS force; p from the paired sign-flip test against the shipped controller.\n\n\
         | variant | effort [N] | x fixed | subjects below fixed | reversals / min | worst wall violation [mm] | p vs shipped |\n|---|---|---|---|---|---|---|\n",
        a.plant, a.scene, a.seed, a.pretrain_seconds, a.seconds
    );
    let shipped = of(0, 0);
    for c in 0..contenders {
        let (name, what) = if c == FIXED { ("fixed impedance", "the paper's constant baseline") } else { (VARIANTS[c].name, VARIANTS[c].what) };
        let effort = of(c, 0);
        let (m, sd) = mean_std(&effort);
        let below = effort.iter().zip(&fixed_effort).filter(|(e, f)| e < f).count();
        let (rev, _) = mean_std(&of(c, 1));
        let wall = of(c, 2).into_iter().fold(0.0f64, f64::max);
        let p = if c == 0 || c == FIXED { f64::NAN } else { paired_sign_flip(&effort, &shipped, a.seed).1 };
        let p_text = if p.is_finite() { format!("{p:.3}") } else { "-".into() };
        md.push_str(&format!("| {name} | {m:.2} ± {sd:.2} | {:.2} | {below} of {n} | {rev:.1} | {:.1} | {p_text} |\n", m / fixed_mean, wall * 1e3));
        rows.push(json!({ "variant": name, "change": what, "effort_rms_n": m, "effort_std": sd, "effort_vs_fixed": m / fixed_mean, "subjects_below_fixed": below, "reversals_per_min": rev, "worst_wall_violation_m": wall, "p_vs_shipped": if p.is_finite() { json!(p) } else { json!(null) }, "efforts": effort }));
    }
    md.push_str("\nVariants:\n\n");
    for v in &VARIANTS {
        md.push_str(&format!("- **{}**: {}\n", v.name, v.what));
    }
    let json = json!({ "plant": a.plant, "scene": a.scene, "seed": a.seed, "subjects": n, "pretrain_seconds": a.pretrain_seconds, "seconds": a.seconds, "variants": rows, "version": env!("CARGO_PKG_VERSION") });
    write_atomic(&a.out.join("ablation.json"), serde_json::to_string_pretty(&json).unwrap().as_bytes())?;
    write_atomic(&a.out.join("ablation.md"), md.as_bytes())?;
    eprint!("{md}");
    eprintln!("-> {}", a.out.join("ablation.md").display());
    Ok(())
}
