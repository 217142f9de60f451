//! emsus's loader steps each Reference FMU (built from the vendored sources) and reproduces the
//! FMU's own reference result (`MODEL_out.csv`, the output of its default experiment), for FMI 2.0
//! and FMI 3.0 where the model has both: every column of a type emsus reads (Float64, Int32,
//! Boolean). Feedthrough, given the inputs of `Feedthrough_in.csv`, hands each one through.

use std::path::Path;

use emsus_fmi_import::{Fmu, Instance, Status, Type};

/// A CSV of the Reference FMUs: its header and rows, each cell split on spaces (arrays).
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<Vec<String>>>) {
    let text = std::fs::read_to_string(path).expect("read the csv");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|c| c.split_whitespace().map(str::to_string).collect())
                .collect()
        })
        .collect();
    (header, rows)
}

fn number(cell: &str) -> f64 {
    match cell {
        "true" => 1.0,
        "false" => 0.0,
        c => c
            .parse()
            .unwrap_or_else(|_| panic!("`{c}` is not a number")),
    }
}

/// Reads variable `name` of `fmu` as numbers (every element of an array).
fn read(i: &mut Instance, fmu: &Fmu, name: &str, n: usize) -> Option<Vec<f64>> {
    let v = fmu.description.variable(name)?;
    let vr = [v.value_reference];
    Some(match v.ty {
        Type::Float64 => {
            let mut out = vec![0.0; n];
            i.get_f64(&vr, &mut out).expect("get Float64");
            out
        }
        Type::Int32 => {
            let mut out = vec![0; n];
            i.get_i32(&vr, &mut out).expect("get Int32");
            out.into_iter().map(f64::from).collect()
        }
        Type::Boolean => {
            let mut out = vec![false; n];
            i.get_bool(&vr, &mut out).expect("get Boolean");
            out.into_iter().map(|b| b as u8 as f64).collect()
        }
        _ => return None,
    })
}

/// Sets the inputs of `fmu` that emsus writes from `row` of the input table; how many it set.
fn write_inputs(i: &mut Instance, fmu: &Fmu, header: &[String], row: &[Vec<String>]) -> usize {
    let mut set = 0;
    for (name, cell) in header.iter().zip(row).skip(1) {
        let Some(v) = fmu.description.variable(name) else {
            continue;
        };
        let vr = [v.value_reference];
        match v.ty {
            Type::Float64 => {
                let x: Vec<f64> = cell.iter().map(|c| number(c)).collect();
                i.set_f64(&vr, &x).expect("set Float64");
            }
            Type::Int32 => {
                let x: Vec<i32> = cell.iter().map(|c| c.parse().expect("an Int32")).collect();
                i.set_i32(&vr, &x).expect("set Int32");
            }
            _ => continue,
        }
        set += 1;
    }
    set
}

/// Runs `model` for FMI `version` as the reference result was made; returns the columns compared.
fn reproduce(model: &str, version: u8) -> usize {
    let folder = emsus_reference_fmus::folder(model);
    let fmu = Fmu::open(&emsus_reference_fmus::fmu(model, version)).expect("open the FMU");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reference/{model}-{version}"));
    let _ = std::fs::remove_dir_all(&dir);
    fmu.unpack(&dir).expect("unpack");
    let (header, rows) = csv(&folder.join(format!("{model}_out.csv")));
    let times: Vec<f64> = rows.iter().map(|r| number(&r[0][0])).collect();
    let h = times[1] - times[0];
    let mut i = Instance::new(&fmu, &dir, model).expect("instantiate");
    i.enter_initialization_mode(0.0, fmu.description.default_stop)
        .expect("enter initialisation");
    i.exit_initialization_mode().expect("exit initialisation");
    let mut compared = 0;
    for (k, row) in rows.iter().enumerate() {
        let t = k as f64 * h;
        assert!(
            (t - times[k]).abs() < 1e-9,
            "{model}: row {k} at {} s, not at {t} s",
            times[k]
        );
        if k > 0 {
            match i.do_step((k - 1) as f64 * h, h) {
                Ok(()) => {}
                // Stair ends its experiment itself at its last row (its values still stand).
                Err(emsus_fmi_import::Error::Status {
                    status: Status::Discard,
                    ..
                }) if k + 1 == rows.len() && model == "Stair" => {}
                Err(e) => panic!("{model} FMI {version}: step {k}: {e}"),
            }
        }
        compared = 0;
        for (name, cell) in header.iter().zip(row).skip(1) {
            let Some(got) = read(&mut i, &fmu, name, cell.len()) else {
                continue;
            };
            for (g, want) in got.iter().zip(cell) {
                let want = number(want);
                assert!(
                    (g - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "{model} FMI {version}: {name} at {t} s is {g}, the reference {want}"
                );
            }
            compared += 1;
        }
    }
    compared
}

#[test]
fn each_reference_fmu_reproduces_its_own_result_in_fmi_2_and_3() {
    for (model, versions) in emsus_reference_fmus::MODELS {
        for &v in versions {
            let columns = reproduce(model, v);
            assert!(columns > 0, "{model} FMI {v}: no column compared");
        }
    }
}

#[test]
fn feedthrough_hands_the_inputs_of_its_input_table_through() {
    let folder = emsus_reference_fmus::folder("Feedthrough");
    let (header, rows) = csv(&folder.join("Feedthrough_in.csv"));
    for version in [2, 3] {
        let fmu = Fmu::open(&emsus_reference_fmus::fmu("Feedthrough", version)).expect("open");
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reference/in-{version}"));
        let _ = std::fs::remove_dir_all(&dir);
        fmu.unpack(&dir).expect("unpack");
        let mut i = Instance::new(&fmu, &dir, "Feedthrough").expect("instantiate");
        i.enter_initialization_mode(0.0, None).expect("initialise");
        i.exit_initialization_mode().expect("initialise");
        for (k, row) in rows.iter().enumerate() {
            assert_eq!(
                write_inputs(&mut i, &fmu, &header, row),
                1,
                "Int32_input only"
            );
            i.do_step(k as f64, 1.0).expect("step");
            let want = number(
                &row[header
                    .iter()
                    .position(|h| h == "Int32_input")
                    .expect("column")][0],
            );
            assert_eq!(read(&mut i, &fmu, "Int32_output", 1), Some(vec![want]));
        }
        // A Float64 input goes through as well.
        let vr = |name: &str| fmu.description.variable(name).expect(name).value_reference;
        i.set_f64(&[vr("Float64_continuous_input")], &[-0.125])
            .expect("set");
        i.do_step(rows.len() as f64, 1.0).expect("step");
        let mut out = [0.0];
        i.get_f64(&[vr("Float64_continuous_output")], &mut out)
            .expect("get");
        assert_eq!(out, [-0.125], "FMI {version}");
    }
}
