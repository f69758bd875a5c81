//! Section 8 of the pipeline report: the paper's figures and claims beside flexmb's
//! numbers (the runs and plots are `paper.rs`'s; the mapping is docs/paper.md's).

use crate::paper::{
    deployment_time, fmt_opt, half_rise, paper_joint, paper_pair, peak_latch, verdict, Paper,
};
use crate::pipeline::yaw;
use procedure::reactions::{component, peak};
use procedure::{Criterion, Errors, Run};

/// The whole section.
pub fn markdown(c: &Paper) -> String {
    let mut md = String::new();
    md.push_str("## 8. The paper, figure by figure\n\nThe paper's joints and axes mapped onto this model (docs/paper.md): R1, R2 are the hinges h10_a, h11_a between the yoke and panel 1; R3, R4 the hinges h20_a, h21_a holding panel 2 (the paper's Table 1 puts panel 2's static modes at \"revolute 3, revolute 4\"). The paper's joint z axis is the hinge axis, so its x and y are the panel's X (span) and Z (normal). Reactions are on the outboard panel, in its axes. Plots in `paper/`.\n\n");
    md.push_str(&fig4(c));
    md.push_str(&figs5to7(c));
    md.push_str(&mode_count(c));
    md.push_str(&fig9(c));
    md.push_str(&figs10and12(c));
    md.push_str(&friction(c));
    md.push_str(&claims(c));
    md
}

fn fig4(c: &Paper) -> String {
    let m = &c.r.panel.report.modes;
    let mut md = String::from("### Fig. 4: panel modes (`paper/fig04_panel_modes.png`)\n\n| mode | paper Hz | flexmb Hz | ratio |\n|---:|---:|---:|---:|\n");
    for (k, paper) in [53.0f64, 61.5].iter().enumerate().take(m.len()) {
        let hz = m[k].frequency_hz;
        md.push_str(&format!(
            "| {} | {paper:.1} | {hz:.2} | {:.3} |\n",
            k + 1,
            hz / paper
        ));
    }
    md.push_str("\nThe paper gives neither the panel's size, its hinge positions nor how its NASTRAN model was held; with the assumed ones (section 1, `fixtures/satellite/README.md`) the frequencies differ. Nothing was tuned towards the paper's.\n\n");
    md
}

/// Peak |component| of a history (NaN where it is indeterminate).
fn pk(h: &[[f64; 6]], k: usize) -> String {
    let v = component(h, k);
    if v.iter().all(|x| x.is_finite()) {
        format!("{:.3e}", peak(&v))
    } else {
        "indeterminate".into()
    }
}

fn figs5to7(c: &Paper) -> String {
    let (rigid, flex) = (&c.r.rigid.run, &c.r.finals.primary);
    let mut md = String::from("### Figs. 5-7: reactions on R3 (`paper/fig05_r3_x.png`, `fig06_r3_y.png`, `fig07_r3_torque.png`)\n\nPeaks over the orbit run. The paper plots the x, y forces and a torque; here the torques across the hinge axis (panel RX, RZ), the axial one (RY) being the spring's.\n\n| reaction | paper x (X) lbf | paper y (Z) lbf | paper z (Y) lbf | RX lbf in | RZ lbf in |\n|---|---:|---:|---:|---:|---:|\n");
    for (label, h) in [
        ("R3 alone, flexible", paper_joint(flex, 3)),
        ("R3+R4, flexible", paper_pair(flex, 3)),
        ("R3+R4, rigid", paper_pair(rigid, 3)),
    ] {
        md.push_str(&format!(
            "| {label} | {} | {} | {} | {} | {} |\n",
            pk(&h, 0),
            pk(&h, 2),
            pk(&h, 1),
            pk(&h, 3),
            pk(&h, 5)
        ));
    }
    md.push('\n');
    md
}

fn err_cells(e: &[Errors; 3]) -> String {
    e.iter()
        .map(|e| format!("{:.2e} / {:.2e}", e.reaction, e.yaw))
        .collect::<Vec<_>>()
        .join(" | ")
}

/// Figs. 6 and 8: the mode-count comparison under the three criteria, the picks and
/// their cost, and the paper's 2 + 4 set.
fn mode_count(c: &Paper) -> String {
    let conv = &c.r.convergence;
    let x = c.x;
    let names: Vec<&str> = Criterion::ALL.iter().map(|k| k.name()).collect();
    let mut md = format!("### Figs. 6 and 8: the number of normal modes (`paper/fig08_r1_x_modes.png`)\n\nErrors against the largest set (reaction / yaw) under the three criteria of `[pipeline] convergence_criterion` (`procedure::criteria`): `max`, the largest difference over the run, latch transients included; `smooth`, the paper's kind, the response averaged over {} s with the latch transients cut out; `peak`, the peak loads only.\n\n| normal modes | modes simulated | {} | {} | {} | wall s |\n|---:|---:|---:|---:|---:|---:|\n", c.p.thresholds.convergence_window, names[0], names[1], names[2]);
    for row in &conv.rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.2} |\n",
            row.normal,
            row.simulated,
            err_cells(&row.errors),
            row.wall_s
        ));
    }
    md.push_str(&format!("| paper's set: {} + X, Z static | {} | {} | {:.2} |\n\nPicks within {:.0}% (the final runs use `{}`):\n\n| criterion | normal modes | modes simulated | wall s of its run |\n|---|---:|---:|---:|\n", x.paper_normal, x.paper_modes, err_cells(&x.paper_errors), x.paper_set.summary.wall_s, conv.tolerance * 100.0, conv.criterion.name()));
    for (k, crit) in Criterion::ALL.iter().enumerate() {
        let n = conv.picks[k];
        let row = conv.rows.iter().find(|r| r.normal == n);
        md.push_str(&format!(
            "| {} | {n} | {} | {} |\n",
            crit.name(),
            row.map_or(0, |r| r.simulated),
            row.map_or("-".into(), |r| format!("{:.2}", r.wall_s))
        ));
    }
    if let Some(e) = &x.two_vs_ten {
        md.push_str(&format!("\nThe paper's own comparison, 2 normal modes against 10 (both with the chosen static modes): max {:.2e} / {:.2e}, smooth {:.2e} / {:.2e}, peak {:.2e} / {:.2e}.\n", e[0].reaction, e[0].yaw, e[1].reaction, e[1].yaw, e[2].reaction, e[2].yaw));
    }
    md.push('\n');
    md
}

fn fig9(c: &Paper) -> String {
    let (rigid, flex) = (&c.r.rigid.run, &c.r.finals.primary);
    let (pr, pf) = (
        peak(&component(&paper_pair(rigid, 1), 0)),
        peak(&component(&paper_pair(flex, 1), 0)),
    );
    format!("### Fig. 9: X reaction on R1, rigid against flexible (`paper/fig09_r1_x_rigid_flexible.png`)\n\n| run | peak R1+R2 X lbf | peak R1 alone X lbf |\n|---|---:|---:|\n| orbit, rigid | {pr:.3e} | indeterminate |\n| orbit, flexible | {pf:.3e} | {} |\n\nFlexible / rigid: {:.3}.\n\n", pk(&paper_joint(flex, 1), 0), pf / pr)
}

fn yaw_row(label: &str, r: &Run, latches: usize) -> String {
    let y = yaw(r);
    format!(
        "| {label} | {} | {:.3} | {:.4} | {:.4} |\n",
        fmt_opt(deployment_time(r, latches)),
        half_rise(&r.time(), &y),
        peak(&y),
        y.last().copied().unwrap_or(f64::NAN)
    )
}

fn figs10and12(c: &Paper) -> String {
    let l = c.p.latches;
    let tt = c.cfg.ground_test.turntable.as_ref();
    let mut md = format!("### Figs. 10 and 12: main-body yaw, with and without cables, and for each cable length (`paper/fig10_yaw.png`, `paper/fig12_yaw_cables.png`)\n\nThe ground test stands the main body on a turntable ({}; `[ground_test.turntable]`), frictionless here as in the paper's model. Deployment: the last latch event; rise: the first time |yaw| reaches half its peak.\n\n| run | deployed at s | yaw rise s | peak yaw deg | final yaw deg |\n|---|---:|---:|---:|---:|\n", tt.map_or("none configured: the main body is held fixed".into(), |t| format!("platter {} lbf in s^2 about the vertical", t.inertia)));
    md.push_str(&yaw_row("orbit (zero g), flexible", &c.r.finals.primary, l));
    md.push_str(&yaw_row("orbit (zero g), rigid", &c.r.rigid.run, l));
    for g in &c.r.finals.cases {
        md.push_str(&yaw_row(
            &format!("ground {}, flexible", g.label),
            &g.flexible,
            l,
        ));
        md.push_str(&yaw_row(&format!("ground {}, rigid", g.label), &g.rigid, l));
    }
    md.push('\n');
    md
}

fn friction(c: &Paper) -> String {
    let Some(g) = c.r.finals.cases.first() else {
        return String::new();
    };
    let Some((mu, fr)) = c.x.friction_mu.and_then(|mu| Some((mu, c.x.study_at(mu)?))) else {
        return "### Friction\n\nNo `[ground_test.hinge_friction]` in the configuration: not run.\n\n".into();
    };
    let l = c.p.latches;
    let f = c
        .cfg
        .ground_test
        .hinge_friction
        .as_ref()
        .expect("with a friction run");
    let tt = c.cfg.ground_test.turntable.as_ref().map_or(0.0, |t| t.mu);
    let mut md = format!("### Friction, which the paper's model left out (`paper/friction_angles.png`, `paper/friction_study.png`)\n\nGround test {}: frictionless (the final runs) against Coulomb friction mu = {mu} in every hinge (pin radius {} in) and mu = {tt} in the turntable's bearing (`[ground_test.hinge_friction]`, `force::friction`, regularisation speed {} in/s), on rigid panels (and flexible ones with `flexible_run = true`). The friction runs use sdirk2: the sticking phases are stiff.\n\n| run | deployed at s | latch times s | peak latch reaction lbf | peak R1+R2 X lbf | final yaw deg | energy dissipated | wall s |\n|---|---:|---|---:|---:|---:|---:|---:|\n", g.label, f.pin_radius, f.stiction_velocity);
    let row = |label: &str, r: &Run| {
        let times: Vec<String> = r
            .summary
            .events
            .iter()
            .map(|e| format!("{:.3}", e.time))
            .collect();
        format!(
            "| {label} | {} | {} | {:.3e} | {:.3e} | {:.4} | {:.3e} | {:.2} |\n",
            fmt_opt(deployment_time(r, l)),
            times.join(", "),
            peak_latch(r),
            peak(&component(&paper_pair(r, 1), 0)),
            yaw(r).last().copied().unwrap_or(f64::NAN),
            r.col("energy.dissipated")
                .last()
                .copied()
                .unwrap_or(f64::NAN),
            r.summary.wall_s
        )
    };
    md.push_str(&row("rigid, frictionless (the paper's model)", &g.rigid));
    md.push_str(&row(&format!("rigid, friction mu {mu}"), fr));
    md.push_str(&row(
        "flexible, frictionless (the paper's model)",
        &g.flexible,
    ));
    match &c.x.friction {
        Some((_, flex)) => md.push_str(&row(&format!("flexible, friction mu {mu}"), flex)),
        None => {
            md.push_str("| flexible, friction | not run (`flexible_run = false`) | | | | | | |\n")
        }
    }
    md.push_str("\nThe study: the same ground test with rigid panels, hinge coefficient varied (the turntable's as above).\n\n| hinge mu | deployed at s | peak latch reaction lbf | final yaw deg | wall s |\n|---:|---:|---:|---:|---:|\n");
    for (mu, r) in &c.x.study {
        md.push_str(&format!(
            "| {mu} | {} | {:.3e} | {:.4} | {:.2} |\n",
            fmt_opt(deployment_time(r, l)),
            peak_latch(r),
            yaw(r).last().copied().unwrap_or(f64::NAN),
            r.summary.wall_s
        ));
    }
    md.push('\n');
    md
}

/// The paper's claims in words, each beside flexmb's number for it.
fn claims(c: &Paper) -> String {
    let mut md = String::from("### The paper's claims\n\n| claim (paper) | figure | flexmb | verdict | why |\n|---|---|---|---|---|\n");
    for (claim, fig, ours, ok, why) in claim_rows(c) {
        md.push_str(&format!(
            "| {claim} | {fig} | {ours} | {} | {why} |\n",
            verdict(ok)
        ));
    }
    md.push('\n');
    md
}

type Claim = (&'static str, &'static str, String, bool, String);

fn claim_rows(c: &Paper) -> Vec<Claim> {
    let mut rows = vec![forces_claim(c), modes_claim(c), rigid_claim(c)];
    rows.extend(cable_claims(c));
    rows.extend(friction_claim(c));
    rows
}

/// Fig. 5's "x and y direction forces are significant and other direction forces are
/// negligible", on R1 over the normal-modes run (the ranking of stage 5).
fn forces_claim(c: &Paper) -> Claim {
    let rk = &c.r.ranking;
    let p = rk.peaks.first().map_or([0.0; 6], |(_, p)| *p);
    let (fx, fy, fz) = (
        p[0] / rk.force_max,
        p[2] / rk.force_max,
        p[1] / rk.force_max,
    );
    let ok = fx >= 0.1 && fy >= 0.1 && fz < 0.01;
    (
        "\"the x and y direction forces are significant and other direction forces are negligible\" (R1)",
        "5",
        format!("of the largest force peak: x {fx:.2}, y {fy:.2}, z {fz:.1e}; the moments RX, RZ reach {:.2}, {:.2} of the largest moment", p[3] / rk.moment_max, p[5] / rk.moment_max),
        ok,
        if ok { "the forces agree; the moments across the hinge axis are not negligible here: the two coaxial hinges of a fold carry the panel's moments, which the paper's single joint per fold did not need to".into() } else { "the force components rank differently with the assumed geometry".into() },
    )
}

/// "The result with two normal modes is very close to the result with 10 normal modes".
fn modes_claim(c: &Paper) -> Claim {
    let tol = c.r.convergence.tolerance;
    match &c.x.two_vs_ten {
        Some(e) => {
            let ok = e[1].reaction <= tol && e[1].yaw <= tol;
            (
                "\"the result with two normal modes is very close to the result with 10 normal modes\"",
                "6, 8",
                format!("2 vs 10: smooth {:.2e} / {:.2e}, max {:.2e} / {:.2e} (reaction / yaw)", e[1].reaction, e[1].yaw, e[0].reaction, e[0].yaw),
                ok,
                if ok { format!("close in the smooth response (within {:.0}%); the latch transients differ more, which the max criterion counts", tol * 100.0) } else { format!("more than {:.0}% apart even in the smooth response", tol * 100.0) },
            )
        }
        None => (
            "\"two normal modes very close to 10\"",
            "6, 8",
            "not run (the largest set is below 10 modes)".into(),
            false,
            "run the pipeline with --modes 10 or more".into(),
        ),
    }
}

/// Fig. 9's "flexible model has larger reaction force than rigid model".
fn rigid_claim(c: &Paper) -> Claim {
    let (rigid, flex) = (&c.r.rigid.run, &c.r.finals.primary);
    let (pr, pf) = (
        peak(&component(&paper_pair(rigid, 1), 0)),
        peak(&component(&paper_pair(flex, 1), 0)),
    );
    let ok = pf > pr;
    (
        "\"flexible model has larger reaction force than rigid model\" (R1 x)",
        "9",
        format!(
            "peak R1+R2 X: flexible {pf:.3e}, rigid {pr:.3e} lbf ({:+.1}%)",
            100.0 * (pf / pr - 1.0)
        ),
        ok,
        if ok {
            "larger, by the panels' elastic response to the latch impacts".into()
        } else {
            "the rigid peak is larger here".into()
        },
    )
}

/// Figs. 10 and 12: the cables against zero g, and the longer cable.
fn cable_claims(c: &Paper) -> Vec<Claim> {
    let l = c.p.latches;
    let cases = &c.r.finals.cases;
    let orbit = &c.r.finals.primary;
    let mut rows = Vec::new();
    if let Some(g) = cases.first() {
        let (to, tg) = (deployment_time(orbit, l), deployment_time(&g.flexible, l));
        let (yo, yg) = (peak(&yaw(orbit)), peak(&yaw(&g.flexible)));
        let ok = (yg - yo).abs() > 0.1 * yo;
        rows.push((
            "\"deployment motion is considerably different from that with gravity-free state\"",
            "10",
            format!(
                "deployed at {} s (zero g) vs {} s ({}); peak yaw {yo:.3} vs {yg:.3} deg",
                fmt_opt(to),
                fmt_opt(tg),
                g.label
            ),
            ok,
            if ok {
                "the cables' pendulum forces and the turntable change the main body's rotation"
                    .into()
            } else {
                "the yaw differs by less than 10%".into()
            },
        ));
    }
    if let [short, .., long] = &cases[..] {
        let rise = |r: &Run| half_rise(&r.time(), &yaw(r));
        let (rs, rl) = (rise(&short.flexible), rise(&long.flexible));
        let (ds, dl) = (
            deployment_time(&short.flexible, l),
            deployment_time(&long.flexible, l),
        );
        let ok = rl > rs;
        rows.push(("\"the longer cable makes the slower response\"", "12", format!("yaw rise {rs:.3} s ({}) vs {rl:.3} s ({}); deployed at {} vs {} s", short.label, long.label, fmt_opt(ds), fmt_opt(dl)), ok, if ok { "the cables hang from anchors above the deployed positions, so their pendulum pull (stiffness m g / L) helps the springs open the wing; a longer cable pulls less and the response is slower".into() } else { "with these cables the longer one does not respond more slowly".into() }));
    }
    rows
}

/// The paper's explanation of its test-against-simulation difference.
fn friction_claim(c: &Paper) -> Option<Claim> {
    let mu = c.x.friction_mu?;
    let g = c.r.finals.cases.first()?;
    let (free, fr, what) = match &c.x.friction {
        Some((_, flex)) => (&g.flexible, flex, "flexible"),
        None => (&g.rigid, c.x.study_at(mu)?, "rigid"),
    };
    let l = c.p.latches;
    let (t0, t1) = (deployment_time(free, l), deployment_time(fr, l));
    let last = |r: &Run| yaw(r).last().copied().unwrap_or(f64::NAN);
    let (y0, y1) = (last(free), last(fr));
    let dt = t0.zip(t1).map_or(f64::INFINITY, |(a, b)| (b - a) / a);
    let dy = (y1 - y0) / y0;
    let ok = dt.abs() > 0.05 || dy.abs() > 0.05;
    Some((
        "\"the effect of friction was not included\" (a reason the test's yaw and the simulation's differ)",
        "10",
        format!("hinge mu {mu}, {what} panels: deployed at {} s against {} s ({:+.1}%), final yaw {y1:.3} against {y0:.3} deg ({:+.1}%)", fmt_opt(t1), fmt_opt(t0), 100.0 * dt, 100.0 * dy),
        ok,
        match (dt.abs() > 0.05, dy.abs() > 0.05) {
            (false, true) => "friction changes the main body's yaw (the quantity of the paper's test comparison) by more than 5% while it hardly moves the deployment time: its torques are small beside the hinge springs' but not beside the slow yaw's".into(),
            (true, _) => "friction moves the deployment time by more than 5%".into(),
            _ => "friction changes neither the deployment time nor the yaw by 5%".into(),
        },
    ))
}
