//! `pmsgp dataset` through the real binary: Jacquard's layout, the same files on any number of
//! threads, a resumed dataset equal to one made in one go, and bad input refused with exit 2
//! before anything is written.

mod common;
use common::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Every file under `dir` (relative path -> bytes), the request (its build and renderer) aside.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn make(out: &Path, extra: &[&str], threads: &str) -> std::process::Output {
    let lone = repo().join("tests/calibration/lone-household.toml");
    let snacks = repo().join("tests/calibration/pair-snacks.toml");
    let scenes = format!("{},{}", lone.display(), snacks.display());
    let mut args = vec![
        "dataset",
        "--scenes",
        &scenes,
        "--images",
        "4",
        "--candidates",
        "3",
        "--image-size",
        "96",
        "--renderer",
        "cpu",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    pmsgp(&args, &[("RAYON_NUM_THREADS", threads)])
}

#[test]
fn a_dataset_is_jacquard_shaped_the_same_on_any_threads_and_when_resumed() {
    let tmp = tempfile::tempdir().unwrap();
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    let o = make(&one, &[], "1");
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.starts_with("4 images (4 made now, 0 resumed)"), "{stdout}");

    let manifest = std::fs::read_to_string(one.join("manifest.csv")).unwrap();
    let mut lines = manifest.lines();
    assert_eq!(
        lines.next().unwrap(),
        "id,group,scene,seed,objects,view,split,candidates,positives,size,setting,labelled,faults,camera_height,camera_yaw_deg,fx,object_pixels,labelled_pixels"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0], format!("{k:06}"), "rows in id order");
        let prefix = one.join(row[1]).join(row[0]);
        for suffix in [
            "_RGB.png",
            "_perfect_depth.tiff",
            "_stereo_depth.tiff",
            "_mask.png",
            "_ignore.png",
            "_grasps.txt",
        ] {
            let f = format!("{}{suffix}", prefix.display());
            assert!(Path::new(&f).exists(), "{f} missing");
        }
        let grasps = std::fs::read_to_string(format!("{}_grasps.txt", prefix.display())).unwrap();
        assert_eq!(
            grasps.lines().count(),
            row[8].parse::<usize>().unwrap(),
            "one line per positive"
        );
        for line in grasps.lines() {
            let v: Vec<f32> = line.split(';').map(|f| f.parse().unwrap()).collect();
            assert_eq!(v.len(), 5, "{line}");
            assert!(
                v[0] >= -0.5 && v[0] < 96.0 && v[1] >= -0.5 && v[1] < 96.0,
                "centre in the image: {line}"
            );
        }
        assert_eq!(row[9], "96");
        // Every pixel showing an object is labelled (_mask.png) or left out (_ignore.png).
        let (objects, labelled): (usize, usize) = (row[16].parse().unwrap(), row[17].parse().unwrap());
        let on = |suffix: &str| {
            let img = image::open(format!("{}{suffix}", prefix.display())).unwrap().to_luma8();
            img.pixels().filter(|p| p.0[0] == 255).count()
        };
        assert!(objects > 0, "{row:?}");
        assert_eq!(on("_mask.png"), labelled, "{row:?}");
        assert_eq!(on("_ignore.png"), objects - labelled, "{row:?}");
    }
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(one.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(json["images"], 4);
    assert_eq!(json["spec"]["candidates"], 3);
    let c = &json["completeness"];
    let (objects, labelled) = rows.iter().fold((0u64, 0u64), |(o, l), r| {
        (o + r[16].parse::<u64>().unwrap(), l + r[17].parse::<u64>().unwrap())
    });
    let total = |key: &str| c[key]["object_pixels"].as_u64().unwrap_or(0);
    assert_eq!(total("lone") + total("pile"), objects, "{c}");
    let tried = |key: &str| c[key]["labelled_pixels"].as_u64().unwrap_or(0);
    assert_eq!(tried("lone") + tried("pile"), labelled, "{c}");

    // Two threads give the same files; then an interruption is simulated by dropping the last
    // two images' manifest rows and files, and --resume makes them again, identically.
    let o = make(&two, &[], "2");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(files(&one), files(&two), "the same dataset on 1 and 2 threads");
    let kept: String = manifest.lines().take(3).map(|l| format!("{l}\n")).collect();
    std::fs::write(two.join("manifest.csv"), format!("{kept}000003,cut-sh")).unwrap();
    for row in &rows[2..] {
        std::fs::remove_file(two.join(row[1]).join(format!("{}_grasps.txt", row[0]))).unwrap();
    }
    let o = make(&two, &["--resume"], "2");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("4 images (2 made now, 2 resumed)"));
    assert_eq!(files(&one), files(&two), "a resumed dataset equals one made in one go");
}

#[test]
fn a_label_record_gets_its_pictures_back_identically_and_a_changed_view_is_refused() {
    // A dataset carried to a fresh machine as its label record (dataset.json, manifest.csv,
    // _grasps.txt): --resume sees each image again, without its physics, and must write the
    // very files the labels were made on.
    let tmp = tempfile::tempdir().unwrap();
    let (whole, record) = (tmp.path().join("whole"), tmp.path().join("record"));
    let o = make(&whole, &[], "2");
    assert!(o.status.success(), "{}", stderr(&o));
    let all = files(&whole);
    for (rel, bytes) in &all {
        let keep = rel == "dataset.json" || rel == "manifest.csv" || rel.ends_with("_grasps.txt");
        if keep {
            let to = record.join(rel);
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            std::fs::write(to, bytes).unwrap();
        }
    }
    assert!(files(&record).len() < all.len());
    let o = make(&record, &["--resume"], "2");
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.starts_with("4 images (0 made now, 0 resumed, 4 seen again for their labels' pictures)"),
        "{stdout}"
    );
    assert_eq!(files(&record), all, "the pictures made again are the ones labelled");

    // A view that does not come out as the one labelled (here its row says one pixel more)
    // would put labels on another picture: exit 2, naming the manifest, the image and the key.
    let manifest = record.join("manifest.csv");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[1].split(',').map(String::from).collect();
    cells[16] = (cells[16].parse::<u64>().unwrap() + 1).to_string();
    lines[1] = cells.join(",");
    std::fs::write(&manifest, lines.join("\n") + "\n").unwrap();
    std::fs::remove_file(record.join(&cells[1]).join("000000_RGB.png")).unwrap();
    let o = make(&record, &["--resume"], "2");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("manifest.csv: image 000000") && e.contains("`object_pixels`"),
        "{e}"
    );
    assert!(
        !record.join(&cells[1]).join("000000_RGB.png").exists(),
        "nothing written for it"
    );
}

#[test]
fn bad_dataset_requests_exit_2_naming_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let o = pmsgp(
        &[
            "dataset",
            "--scenes",
            "no/such.toml",
            "--images",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no/such.toml"), "{}", stderr(&o));
    assert!(!out.exists(), "nothing written for a bad request");

    let scene = repo().join("tests/calibration/lone-toys.toml");
    let scene = scene.to_str().unwrap();
    for (args, says) in [
        (vec!["--images", "0"], "--images"),
        (vec!["--images", "2", "--image-size", "8"], "--image-size"),
        (vec!["--images", "2", "--lone-fraction", "1.5"], "--lone-fraction"),
        // The mesh folder is read once, for all images, and before anything is written.
        (
            vec!["--images", "1", "--mesh-images", "1", "--mesh-dir", "no/such/meshes"],
            "no/such/meshes",
        ),
    ] {
        let mut a = vec!["dataset", "--scenes", scene, "--out", out.to_str().unwrap()];
        a.extend(args);
        let o = pmsgp(&a, &[]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(says), "{}", stderr(&o));
        assert!(!out.exists());
    }

    // A folder that holds a dataset is not mixed with another request.
    let base = [
        "dataset",
        "--scenes",
        scene,
        "--images",
        "1",
        "--candidates",
        "1",
        "--image-size",
        "64",
    ];
    let with = |extra: &[&str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--renderer", "cpu", "--out", out.to_str().unwrap()]);
        pmsgp(&a, &[])
    };
    assert!(with(&[]).status.success());
    let o = with(&[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("dataset.json: a dataset is already here"),
        "{}",
        stderr(&o)
    );
    let o = with(&["--resume", "--seed", "9"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("different `seed`"), "{}", stderr(&o));
    let o = with(&["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("1 images (0 made now, 1 resumed)"));
}

#[test]
fn a_mesh_folder_to_train_on_goes_to_train_and_test_and_a_resume_keeps_its_split() {
    let tmp = tempfile::tempdir().unwrap();
    let meshes = mesh_dir(
        tmp.path(),
        &[
            ("a.obj", &box_obj([0.0; 3], [0.05, 0.03, 0.03], 0)),
            ("b.obj", &box_obj([0.0; 3], [0.04, 0.04, 0.02], 0)),
        ],
    );
    let out = tmp.path().join("d");
    let scene = repo().join("tests/calibration/lone-toys.toml");
    let run = |extra: &[&str]| {
        let mut a = vec![
            "dataset",
            "--scenes",
            scene.to_str().unwrap(),
            "--images",
            "0",
            "--mesh-dir",
            meshes.to_str().unwrap(),
            "--mesh-images",
            "12",
            "--candidates",
            "1",
            "--image-size",
            "64",
            "--lone-fraction",
            "1",
            "--renderer",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        pmsgp(&a, &[])
    };
    let o = run(&["--mesh-split", "sideways"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--mesh-split"), "{}", stderr(&o));
    assert!(!out.exists());

    let o = run(&["--mesh-split", "train"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
    let splits: Vec<&str> = manifest.lines().skip(1).map(|l| l.split(',').nth(6).unwrap()).collect();
    assert_eq!(splits.len(), 12);
    assert!(splits.iter().all(|s| *s == "train" || *s == "test"), "{splits:?}");
    assert!(splits.contains(&"train"), "{splits:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(json["mesh_split"], "train");

    // The default request (`objects`) is another request: a resume of it is refused, by name.
    let o = run(&["--resume"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("different `mesh_split`"), "{}", stderr(&o));
    let o = run(&["--mesh-split", "train", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("12 images (0 made now, 12 resumed)"));
}

#[test]
fn accuracy_scores_a_model_by_the_papers_rule_in_jacquards_angle_convention() {
    let tmp = tempfile::tempdir().unwrap();
    let model = onnx_model("grconvnet-tiny.onnx");
    let model = model.to_str().unwrap();
    // The tiny model puts its quality on whatever stands 5 mm above the mean, at 30 degrees
    // anticlockwise (GR-ConvNet's convention) and 45 px: Jacquard's -30.
    for (theta, acc) in [(-30.0, "Acc 100.0 %"), (-5.0, "Acc 100.0 %"), (30.0, "Acc 0.0 %")] {
        let dir = tmp.path().join(format!("t{theta}"));
        hand_made(&dir, theta);
        let per = dir.join("per.csv");
        let json = dir.join("acc.json");
        let o = pmsgp(
            &[
                "accuracy",
                "--model",
                model,
                "--dataset",
                dir.to_str().unwrap(),
                "--per-image",
                per.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ],
            &[],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let stdout = String::from_utf8_lossy(&o.stdout);
        let rows = std::fs::read_to_string(&per).unwrap();
        assert!(stdout.starts_with(acc), "theta {theta}: {stdout}{rows}");
        let row: Vec<&str> = rows.lines().nth(1).unwrap().split(',').collect();
        let (x, y, t) = (
            row[2].parse::<f32>().unwrap(),
            row[3].parse::<f32>().unwrap(),
            row[4].parse::<f32>().unwrap(),
        );
        assert!(x == 98.0 && y == 98.0, "the peak at the square's centre: {rows}");
        assert!(
            (t + 30.0).abs() < 0.5,
            "the top grasp at -30 degrees, Jacquard's convention: {rows}"
        );
        let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        assert_eq!(j["images"], 1);
        assert_eq!(j["split"], "test");
        // The one image is a lone object's aligned view: the breakdown holds it alone.
        let by = j["by_setting"].as_object().unwrap();
        assert_eq!(by.keys().collect::<Vec<_>>(), ["lone/aligned"]);
        assert_eq!(by["lone/aligned"]["n"], 1);
        assert_eq!(by["lone/aligned"]["k"], j["acc"]["k"]);
    }
    let dir = tmp.path().join("t-30");
    let o = pmsgp(
        &[
            "accuracy",
            "--model",
            model,
            "--dataset",
            dir.to_str().unwrap(),
            "--split",
            "val",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--split"), "{}", stderr(&o));
    let o = pmsgp(
        &["accuracy", "--model", model, "--dataset", tmp.path().to_str().unwrap()],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("manifest.csv"), "{}", stderr(&o));
    let o = pmsgp(
        &[
            "accuracy",
            "--model",
            model,
            "--dataset",
            dir.to_str().unwrap(),
            "--split",
            "train",
        ],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "a split with no image is an error, not 0 %");
}

#[test]
fn accuracy_scores_the_model_free_detector_by_name_and_refuses_a_model_it_would_not_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("data");
    hand_made(&dir, -30.0);
    let json = dir.join("acc.json");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["accuracy", "--dataset", dir.to_str().unwrap()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        pmsgp(&a.iter().map(String::as_str).collect::<Vec<_>>(), &[])
    };
    let o = run(&["--detector", "antipodal", "--json", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.starts_with("Acc ") && stdout.trim_end().ends_with("by antipodal"),
        "{stdout}"
    );
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(j["detector"], "antipodal");
    assert_eq!(j["images"], 1);
    assert!(j.get("model").is_none() && j.get("model_sha256").is_none(), "{j}");
    // A model file with a detector that runs none would be ignored: refused, naming the flag.
    let model = onnx_model("grconvnet-tiny.onnx");
    let o = run(&["--detector", "antipodal", "--model", model.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--model") && stderr(&o).contains("antipodal"),
        "{}",
        stderr(&o)
    );
    let o = run(&["--detector", "no-such"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no-such"), "{}", stderr(&o));
    // Neither a model nor a detector: nothing to score.
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--model"), "{}", stderr(&o));
}

#[test]
fn a_dataset_with_a_missing_mask_a_truncated_tiff_or_a_nan_grasp_is_exit_2_naming_the_file() {
    // The same three cases the Python reader refuses (scripts/train/tests/test_bad_input.py).
    let tmp = tempfile::tempdir().unwrap();
    let model = onnx_model("grconvnet-tiny.onnx");
    for (case, file) in [
        ("mask", "g/000000_mask.png"),
        ("tiff", "g/000000_stereo_depth.tiff"),
        ("nan", "g/000000_grasps.txt"),
    ] {
        let dir = tmp.path().join(case);
        hand_made(&dir, -30.0);
        let f = dir.join(file);
        match case {
            "mask" => std::fs::remove_file(&f).unwrap(),
            "tiff" => {
                let bytes = std::fs::read(&f).unwrap();
                std::fs::write(&f, &bytes[..1000]).unwrap();
            }
            _ => {
                let text = std::fs::read_to_string(&f).unwrap();
                std::fs::write(&f, format!("NaN;10;20;30;8\n{text}")).unwrap();
            }
        }
        let o = pmsgp(
            &[
                "accuracy",
                "--model",
                model.to_str().unwrap(),
                "--dataset",
                dir.to_str().unwrap(),
            ],
            &[],
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{case}: {err}");
        assert!(
            err.trim_end().lines().count() == 1 && err.contains(f.to_str().unwrap()),
            "{case}: one line naming {}: {err}",
            f.display()
        );
    }
}
