//! Calibration files: round trips are exact to the 17 significant digits written; the OpenCV
//! sample's files must parse to the values printed in them; malformed files must name the file
//! and the field.

use nalgebra::{Matrix3, Matrix3x4, Vector3};
use stereotype_calib::files::{
    CameraInfo, Node, camera_info_to_yaml, parse_camera_info, parse_yaml, read_document,
    rig_to_yaml,
};
use stereotype_calib::{
    CalibError, Camera, DistortionModel, RectifyParams, Rig, read_rig, stereo_rectify, write_rig,
};
use stereotype_core::Size;
use stereotype_geom::Pose;

type R = Result<(), Box<dyn std::error::Error>>;

fn rig() -> Rig {
    let l = Camera::with_distortion(
        DistortionModel::BrownConrady,
        536.07,
        536.01,
        342.37,
        235.53,
        &[-0.265, -0.0466, 0.0018, -0.0003, 0.252],
    )
    .unwrap();
    let r = Camera::with_distortion(
        DistortionModel::Rational,
        542.3,
        541.6,
        328.3,
        246.9,
        &[-0.28, 0.1, -0.0005, 0.0013, -0.02, 0.01, 0.002, -0.001],
    )
    .unwrap();
    let p = Pose::from_rvec_t(
        &Vector3::new(0.0003, 0.0053, -0.0041),
        Vector3::new(-83.6, 1.04, 1.32),
    );
    let (e, f) = stereotype_calib::stereo::essential_fundamental(&l, &r, &p);
    let rect = stereo_rectify(
        &l,
        &r,
        &p,
        Size::new(640, 480),
        &RectifyParams {
            alpha: Some(0.0),
            ..Default::default()
        },
    )
    .unwrap();
    Rig {
        left: l,
        right: r,
        right_from_left: p,
        essential: e,
        fundamental: f,
        rectification: Some(rect),
        image_size: Size::new(640, 480),
    }
}

#[test]
fn rig_round_trip() -> R {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("rig.yaml");
    let want = rig();
    write_rig(&path, &want)?;
    let got = read_rig(&path)?;
    assert_eq!(got.left.model, want.left.model);
    assert_eq!(got.right.model, DistortionModel::Rational);
    assert!((got.left.k() - want.left.k()).abs().max() < 1e-12);
    assert!(
        (got.right_from_left.rotation - want.right_from_left.rotation)
            .abs()
            .max()
            < 1e-15
    );
    assert_eq!(
        got.rectification.unwrap().roi1,
        want.rectification.unwrap().roi1
    );
    assert!(
        (got.rectification.unwrap().q - want.rectification.unwrap().q)
            .abs()
            .max()
            < 1e-12
    );
    let text = rig_to_yaml(&want);
    assert!(text.starts_with("%YAML:1.0\n"));
    Ok(())
}

#[test]
// The literals are copied digit for digit from the files (more digits than f64 holds).
#[allow(clippy::excessive_precision)]
fn reads_the_opencv_sample_files() -> R {
    let Some(dir) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6")? else {
        return Ok(());
    };
    let doc = read_document(dir.join("intrinsics.yml"))?;
    let m1 = doc.matrix("M1", 3, 3)?;
    assert!((m1[(0, 0)] - 5.3480326845051309e+02).abs() < 1e-9);
    assert_eq!(doc.vector("D2")?.len(), 5);
    assert!((doc.vector("D1")?[1] - -1.0354662043042675e+00).abs() < 1e-12);
    let li = read_document(dir.join("left_intrinsics.yml"))?;
    assert_eq!(li.number("nframes")?, 13.0);
    assert_eq!(li.matrix("extrinsic_parameters", 13, 6)?.nrows(), 13);
    let cam =
        stereotype_calib::files::camera_from(&li, "camera_matrix", "distortion_coefficients", "-")?;
    assert!(
        (cam.fx - 5.3591573396163199e+02).abs() < 1e-9
            && (cam.dist[4] - 2.3839153080878486e-01).abs() < 1e-12
    );
    let cal = read_document(dir.join("calibration.yml"))?;
    match cal.get("images")? {
        Node::List(v) => assert_eq!(v.len(), 13),
        other => panic!("{other:?}"),
    }
    let xml = read_document(dir.join("stereo_calib.xml"))?;
    match xml.get("imagelist")? {
        Node::List(v) => {
            assert_eq!(v.len(), 26);
            assert_eq!(v[0], "left01.jpg");
        }
        other => panic!("{other:?}"),
    }
    Ok(())
}

#[test]
fn camera_info_round_trip() -> R {
    let ci = CameraInfo {
        name: "left".into(),
        size: Size::new(640, 480),
        camera: Camera::with_distortion(
            DistortionModel::KannalaBrandt,
            300.0,
            301.0,
            320.0,
            240.0,
            &[0.01, -0.002, 0.0003, -0.00004],
        )?,
        rectification: Matrix3::identity(),
        projection: Matrix3x4::new(
            300.0, 0.0, 320.0, 0.0, 0.0, 301.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ),
    };
    let text = camera_info_to_yaml(&ci);
    assert!(text.contains("distortion_model: equidistant"));
    let back = parse_camera_info(&text, std::path::Path::new("mem.yaml"))?;
    assert_eq!(back, ci);
    Ok(())
}

fn field_of(e: CalibError) -> (String, String) {
    match e {
        CalibError::File { path, field, .. } => (path.display().to_string(), field),
        other => panic!("not a file error: {other}"),
    }
}

#[test]
fn malformed_files_name_file_and_field() -> R {
    let p = std::path::Path::new("bad.yaml");
    let text =
        "%YAML:1.0\nK1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1, 2, 3 ]\n";
    let (path, field) = field_of(parse_yaml(text, p).unwrap_err());
    assert_eq!((path.as_str(), field.as_str()), ("bad.yaml", "K1.data"));
    let text = "K1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1, 2, x, 4, 5, 6, 7, 8, 9 ]\n";
    assert_eq!(field_of(parse_yaml(text, p).unwrap_err()).1, "K1.data[2]");
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("rig.yaml");
    let mut text = rig_to_yaml(&rig());
    text = text.replace("image_width: 640\n", "");
    std::fs::write(&path, &text)?;
    let (fp, field) = field_of(read_rig(&path).unwrap_err());
    assert!(fp.ends_with("rig.yaml"));
    assert_eq!(field, "image_width");
    let err = read_rig(dir.path().join("missing.yaml")).unwrap_err();
    assert!(err.to_string().contains("missing.yaml"));
    let (_, field) = field_of(parse_camera_info("image_width: 1\n", p).unwrap_err());
    assert_eq!(field, "camera_matrix");
    Ok(())
}
