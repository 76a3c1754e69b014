use super::*;
use exoarm_control::metrics::power::TARE_SETTLE_S;

/// `n` samples from exercise time `t0_s` on, 1 ms apart.
fn chunk(t0_s: f64, n: usize, dofs: usize, forces: usize) -> DecodedChunk {
    DecodedChunk {
        t_s: (0..n).map(|i| t0_s + i as f64 * 0.001).collect(),
        reference: vec![vec![f32::NAN; n]; dofs],
        position: vec![vec![0.0; n]; dofs],
        force: vec![vec![0.0; n]; forces],
        phase: vec![2; n],
        rep: vec![0; n],
        effort: vec![vec![f32::NAN; n]; dofs],
        modelled_effort: vec![vec![f32::NAN; n]; dofs],
        limb_model_effort: vec![vec![f32::NAN; n]; dofs],
        assistance: vec![f32::NAN; n],
    }
}

#[test]
fn the_header_follows_the_contract_and_empty_references_stay_empty() {
    let layout = ChannelLayout {
        dofs: vec!["gh_x_m".into()],
        forces: vec!["ee_fx_n".into()],
    };
    assert_eq!(
        layout.header(),
        "t_s,ref.gh_x_m,pos.gh_x_m,force.ee_fx_n,phase,rep,effort.gh_x_m,interaction.gh_x_m,\
         support\n"
    );
    // From the tare's settling time on (before it, a sensed interaction is not known).
    let chunk = DecodedChunk {
        t_s: vec![TARE_SETTLE_S, TARE_SETTLE_S + 0.001],
        reference: vec![vec![f32::NAN, 0.5]],
        position: vec![vec![0.25, 0.5]],
        force: vec![vec![1.5, -2.0]],
        phase: vec![1, 2],
        rep: vec![0, 1],
        effort: vec![vec![f32::NAN, 3.25]],
        modelled_effort: vec![vec![f32::NAN, 0.5]],
        limb_model_effort: vec![vec![f32::NAN, 0.0]],
        assistance: vec![f32::NAN, 1.0],
    };
    let mut out = String::new();
    RowWriter::new(&layout).write_rows(&mut out, &chunk);
    // The interaction on gh_x_m is the F/T channel's change from its reading at the tare
    // (1.5 N), where the DoF has a reference.
    assert_eq!(
        out,
        "0.250000,,0.25,1.5,ramp_in,0,,,\n0.251000,0.5,0.5,-2,steady,1,3.25,-3.5,1\n"
    );
}

#[test]
fn interaction_is_minus_the_effort_without_a_sensor_and_tared_across_chunks() {
    // elbow_rad (no sensor), flexion_rad (ee_ty_nm), elbow_y_m (measured only).
    let layout = ChannelLayout {
        dofs: vec!["elbow_rad".into(), "flexion_rad".into(), "elbow_y_m".into()],
        forces: vec!["ee_fx_n".into(), "ee_ty_nm".into()],
    };
    let header: Vec<String> = layout
        .header()
        .trim_end()
        .split(',')
        .map(String::from)
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    // The first sample before the tare settles, the rest after it.
    let mut first = chunk(TARE_SETTLE_S - 0.001, 2, 3, 2);
    let mut second = chunk(TARE_SETTLE_S + 0.001, 1, 3, 2);
    for c in [&mut first, &mut second] {
        for d in 0..2 {
            c.reference[d].fill(0.1);
        }
        c.assistance.fill(0.5);
    }
    first.force[1] = vec![1.0, 2.0]; // the tare is the reading when it settles
    first.effort[0] = vec![4.0, -1.5];
    first.effort[1] = vec![9.0, 9.0];
    second.force[1] = vec![2.75];
    second.effort[0] = vec![0.25];
    second.effort[1] = vec![9.0];
    let mut out = String::new();
    let mut rows = RowWriter::new(&layout);
    rows.write_rows(&mut out, &first);
    rows.write_rows(&mut out, &second);
    let rows: Vec<Vec<&str>> = out.lines().map(|l| l.split(',').collect()).collect();
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let at = |r: usize, name: &str| rows[r][col(name)];
    assert_eq!(
        (0..3)
            .map(|r| at(r, "interaction.elbow_rad"))
            .collect::<Vec<_>>(),
        ["-4", "1.5", "-0.25"]
    );
    assert_eq!(
        (0..3)
            .map(|r| at(r, "interaction.flexion_rad"))
            .collect::<Vec<_>>(),
        ["", "0", "0.75"]
    );
    assert_eq!(at(2, "effort.flexion_rad"), "9");
    for r in 0..3 {
        assert_eq!(at(r, "effort.elbow_y_m"), "");
        assert_eq!(at(r, "interaction.elbow_y_m"), "");
        assert_eq!(at(r, "support"), "0.5");
    }
}
