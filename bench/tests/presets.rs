//! The shipped presets parse, validate for every family, and carry the paper's per-family
//! choices.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::path::Path;

use mac_bench::{ConfigLoader, Method};
use mac_rl::model::EmbeddingSelection;
use mac_rl::nn::Activation;
use mac_rl::planner::MacConfig;

fn preset(name: &str) -> mac_bench::RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../presets")
        .join(format!("{name}.toml"));
    ConfigLoader::from_file(&path).unwrap().build().unwrap()
}

#[test]
fn presets_resolve_for_every_family() {
    for name in ["quick", "cpu", "paper", "toy"] {
        let cfg = preset(name);
        for f in &cfg.families {
            let fc = cfg.resolve(f).unwrap();
            assert_eq!(
                fc.test.steps_per_task,
                if name == "toy" { 200 } else { 500 }
            );
            let mut methods = Method::TABLE.to_vec();
            if name == "cpu" || name == "quick" {
                methods.push(Method::Reference);
            }
            assert_eq!(fc.test.methods, methods, "{name} {f}");
        }
    }
}

/// The `cpu` preset aggregates the planners' own rollouts on the two cheetahs only (the Ants'
/// budget is spent): five rounds of 500 planner steps per training task on
/// HalfCheetah-disabled (5 tasks) and six of 250 on the pier (9 tasks), each weighted as 5000
/// transitions of the task's 100 000. The quick preset runs one round of 500 steps on both
/// cheetahs (chosen on validation episodes), the paper preset none.
#[test]
fn only_the_cpu_and_quick_presets_aggregate_and_only_on_the_cheetahs() {
    for name in ["quick", "cpu", "paper"] {
        let cfg = preset(name);
        for f in &cfg.families {
            let ag = cfg.resolve(f).unwrap().aggregate;
            if name == "quick" {
                let want = if f.starts_with("half_cheetah") { 1 } else { 0 };
                assert_eq!(ag.rounds, want, "{name} {f}");
                if want > 0 {
                    assert_eq!(
                        (ag.rollouts * ag.rollout_len * ag.repeat, ag.iterations),
                        (5000, 1000)
                    );
                }
                continue;
            }
            let on = name == "cpu" && f.starts_with("half_cheetah");
            let rounds = match (on, f.as_str()) {
                (false, _) => 0,
                (true, "half_cheetah_pier") => 6,
                (true, _) => 5,
            };
            assert_eq!(ag.rounds, rounds, "{name} {f}");
            if on {
                let steps = ag.rollouts * ag.rollout_len;
                assert_eq!(steps, if f == "half_cheetah_pier" { 250 } else { 500 });
                assert_eq!((steps * ag.repeat, ag.iterations), (5000, 2000), "{f}");
            }
        }
    }
}

#[test]
fn the_paper_preset_has_the_authors_numbers() {
    let cfg = preset("paper");
    let hc = cfg.resolve("half_cheetah_disabled").unwrap();
    assert_eq!(hc.model.hidden, vec![512, 512, 512]);
    assert_eq!(hc.model.embedding_dim, 10);
    assert_eq!(hc.model.activation, Activation::LeakyRelu);
    assert_eq!((hc.reptile.inner_steps, hc.reptile.outer_lr), (194, 0.8));
    assert_eq!((hc.adapt.window, hc.adapt.steps), (16, 70));
    // The authors' softmax is followed by its argmax (sample_model false): the presets say argmax.
    assert_eq!(hc.adapt.selection, EmbeddingSelection::Argmax);
    assert_eq!(
        (hc.mac.population, hc.mac.elites, hc.mac.horizon),
        (8192, 512, 23)
    );
    assert_eq!((hc.rmpc.horizon, hc.fmpc.horizon), (22, 23));
    let ag = cfg.resolve("ant_gravity").unwrap();
    assert_eq!((ag.data.rollouts, ag.data.rollout_len), (100, 1000));
    assert_eq!(ag.model.embedding_dim, 2);
    assert_eq!(ag.reference.steps, 2_800_000);
    assert_eq!(ag.reference.sac.masked_observations, vec![0, 1]);
    assert_eq!(hc.reference.sac.masked_observations, vec![0]);
    let pier = cfg.resolve("half_cheetah_pier").unwrap();
    assert_eq!(pier.fmpc.population, 8192);
    // The quick preset keeps the per-family choices at a smaller scale.
    let q = preset("quick").resolve("half_cheetah_disabled").unwrap();
    assert_eq!(q.model.embedding_dim, 10);
    assert_eq!(q.adapt.window, 16);
    for f in &preset("quick").families {
        let fc = preset("quick").resolve(f).unwrap();
        assert_eq!(fc.adapt.selection, EmbeddingSelection::Argmax, "{f}");
    }
    assert!(q.mac.population < hc.mac.population);
}

#[test]
fn paper_and_quick_presets_agree_on_what_the_network_sees_and_mac_paper_is_the_papers() {
    let (paper, quick) = (preset("paper"), preset("quick"));
    for f in &paper.families {
        let (p, q) = (paper.resolve(f).unwrap(), quick.resolve(f).unwrap());
        assert_eq!(p.model.ignored_inputs, q.model.ignored_inputs, "{f}");
        assert_eq!(
            p.model.ignored_inputs, p.reference.sac.masked_observations,
            "{f}: the model and SAC hide the same positions"
        );
        for (name, c) in [("paper", &p), ("quick", &q)] {
            let want = MacConfig {
                population: c.mac.population,
                horizon: c.mac.horizon,
                elites: c.mac.elites,
                ..MacConfig::paper()
            };
            assert_eq!(
                c.mac_paper.0, want,
                "{name} / {f}: MAC (paper) at MAC's scale"
            );
            assert_ne!(c.mac, want, "{name} / {f}: MAC keeps our extras");
        }
    }
}

/// The `cpu` preset plans RMPC and FMPC with CEM at random shooting's model cost (1000 rows per
/// control step) on every family, the quick preset on both cheetahs (500 rows, as its random
/// shooting on the Ants, where CEM did not hold on validation); the paper preset keeps the
/// paper's random shooting.
#[test]
fn only_the_cpu_and_quick_presets_plan_the_baselines_with_cem() {
    use mac_bench::MpcPlanner;
    for name in ["quick", "cpu", "paper"] {
        let cfg = preset(name);
        for f in &cfg.families {
            let fc = cfg.resolve(f).unwrap();
            for mpc in [&fc.rmpc, &fc.fmpc] {
                match mpc.planner(0) {
                    MpcPlanner::Cem(c) if name == "quick" => {
                        assert!(f.starts_with("half_cheetah"), "{name} {f}");
                        assert_eq!((c.population, c.iterations, c.elites), (100, 5, 10));
                        assert_eq!(mpc.rows_per_step(), 500);
                    }
                    MpcPlanner::Cem(c) => {
                        assert_eq!(name, "cpu", "{name} {f}");
                        assert_eq!((c.population, c.iterations, c.elites), (200, 5, 20));
                        assert_eq!(mpc.rows_per_step(), 1000);
                    }
                    MpcPlanner::Shooting(_) => {
                        assert_ne!(name, "cpu", "{f}");
                        assert!(name != "quick" || f.starts_with("ant"), "{f}");
                    }
                    other => panic!("{name} {f}: Table I's baselines plan with {other:?}"),
                }
            }
        }
    }
}

/// The `beyond` preset runs the ensemble methods beside their single-network selves at the
/// `cpu` preset's scale on the paper's data only: random-action rollouts, no policy rollouts,
/// no aggregation; five members, TS∞, and iCEM for the ensemble FMPC.
#[test]
fn the_beyond_preset_keeps_the_papers_data_and_plans_the_ensemble_with_icem() {
    let (beyond, cpu) = (preset("beyond"), preset("cpu"));
    assert_eq!(beyond.families, ["ant_disabled", "half_cheetah_disabled"]);
    for f in &beyond.families {
        let (b, c) = (beyond.resolve(f).unwrap(), cpu.resolve(f).unwrap());
        assert_eq!(
            b.test.methods,
            [
                Method::Fmpc,
                Method::FmpcEnsemble,
                Method::Mac,
                Method::MacEnsemble,
                Method::Reference
            ]
        );
        assert_eq!((b.aggregate.rounds, b.policy_data.rollouts), (0, 0), "{f}");
        // The cpu preset's scale: the same model, meta-training, adaptation and planners.
        assert_eq!(
            (&b.model, &b.reptile, &b.adapt, &b.fmpc, &b.mac, &b.data),
            (&c.model, &c.reptile, &c.adapt, &c.fmpc, &c.mac, &c.data),
            "{f}"
        );
        let e = b.ensemble_config();
        assert_eq!(e.members, 5);
        assert_eq!(e.propagation, mac_rl::model::Propagation::TsInf);
        let p = b.mpc_config(Method::FmpcEnsemble).unwrap();
        // FMPC's model rows per step and member (iCEM's shrinking population: at most).
        let rows = (p.rows_per_step(), b.fmpc.rows_per_step());
        assert!(
            rows.0 <= rows.1 && rows.0 * 100 >= rows.1 * 99,
            "{f}: {rows:?}"
        );
        assert!(
            matches!(p.planner(0), mac_bench::MpcPlanner::Icem(_)),
            "{f}"
        );
    }
}
