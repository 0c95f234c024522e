//! `mac-bench oracle`: the planners on the engine's own dynamics, at equal model rows.

use anyhow::{Context, Result, bail};
use mac_bench::oracle::{OracleRequest, OracleSettings, compare_on_oracle, oracle_markdown};

use crate::cli::provenance::provenance;
use crate::{OracleArgs, configure, preset, root};

/// `mac-bench oracle`.
pub fn cmd_oracle(args: &OracleArgs) -> Result<()> {
    let (loader, _, factory) = preset(&args.config)?;
    let mut extra = Vec::new();
    if let Some(seeds) = args.seeds {
        extra.push(format!("test.seeds={seeds}"));
    }
    let cfg = configure(loader, factory.as_ref(), &args.config, &extra)?;
    let [family] = cfg.families.as_slice() else {
        bail!(
            "oracle compares planners on one family; give one with --env (got {})",
            cfg.families.join(", ")
        );
    };
    let fc = cfg.resolve(family)?;
    let settings = {
        let mut s = OracleSettings::default();
        if let Some(b) = args.icem_beta {
            s.icem.noise_beta = b;
        }
        if let Some(l) = args.mppi_lambda {
            s.mppi.lambda = l;
        }
        s
    };
    if args.check {
        let task = factory.family(family)?.task;
        for &p in &args.planners {
            mac_bench::oracle::oracle_planner_config(&fc.fmpc, p, &settings)
                .build(0, task.clone())
                .with_context(|| format!("the {} planner", p.label()))?;
        }
        println!("configuration ok: {family}, planners {:?}", args.planners);
        return Ok(());
    }
    let steps = args.steps.unwrap_or(fc.test.steps_per_task);
    let copies = args.threads.unwrap_or_else(rayon::current_num_threads);
    let bar = indicatif::ProgressBar::new(0);
    if args.quiet {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let cmp = compare_on_oracle(
        factory.as_ref(),
        &OracleRequest {
            family,
            config: &fc,
            planners: &args.planners,
            steps,
            copies,
            settings,
        },
        |planner, episode, episodes| {
            bar.set_length(episodes as u64);
            bar.set_position(episode as u64);
            bar.set_message(planner.label());
        },
    )?;
    bar.finish_and_clear();
    let p = provenance(None);
    let commit = p.git_commit.as_deref().unwrap_or("unknown");
    let dirty = if p.git_dirty == Some(true) {
        "-dirty"
    } else {
        ""
    };
    let cpu = p.cpu_model.as_deref().unwrap_or("unknown CPU");
    let isa = p.isa.as_deref().unwrap_or("unknown ISA");
    let text = format!(
        "commit: {commit}{dirty}\ncpu: {cpu}, {isa}, {copies} engine copies\ncommand: {}\n\
         family: {family}, split {}, tasks {} × {} seeds, {steps} control steps each\n\n{}",
        p.command.join(" "),
        fc.test.split.as_str(),
        cmp.tasks.join(", "),
        cmp.seeds.len(),
        oracle_markdown(&cmp.rows)
    );
    print!("{text}");
    if let Some(name) = &args.save {
        let dir = root().join("results/oracle");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(format!("{name}.md"));
        mac_rl::data::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        println!("saved {}", path.display());
    }
    Ok(())
}
