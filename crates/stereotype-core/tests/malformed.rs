//! Every error path of the file readers and writers: each malformed input gives the matching
//! `CoreError` variant, naming the file, and never panics.

use std::path::Path;

use stereotype_core::{CoreError, Image, io};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[track_caller]
fn assert_malformed(r: Result<impl std::fmt::Debug, CoreError>, field_part: &str, path: &Path) {
    match r {
        Err(e @ CoreError::Malformed { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains(field_part),
                "{msg} should mention {field_part}"
            );
            assert!(
                msg.contains(&path.display().to_string()),
                "{msg} should name the file"
            );
        }
        other => panic!("expected Malformed({field_part}), got {other:?}"),
    }
}

#[test]
fn pfm_errors() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "a.pfm", b"PX\n2 2\n-1\n");
    assert_malformed(io::read_pfm(&p), "magic", &p);
    let p = write(d.path(), "b.pfm", b"Pf\n2\n");
    assert_malformed(io::read_pfm(&p), "height", &p);
    let p = write(d.path(), "c.pfm", b"Pf\nx 2\n-1\n");
    assert_malformed(io::read_pfm(&p), "width", &p);
    let p = write(d.path(), "d.pfm", b"Pf\n2 2\n0\n");
    assert_malformed(io::read_pfm(&p), "scale", &p);
    let p = write(d.path(), "e.pfm", b"Pf\n2 2\nabc\n");
    assert_malformed(io::read_pfm(&p), "scale", &p);
    let p = write(d.path(), "f.pfm", b"Pf\n0 2\n-1\n");
    assert_malformed(io::read_pfm(&p), "size", &p);
    let p = write(d.path(), "g.pfm", b"Pf\n2 2\n-1\n\0\0\0\0\0\0");
    assert!(matches!(
        io::read_pfm(&p),
        Err(CoreError::Truncated {
            expected: 16,
            got: 6,
            ..
        })
    ));
    let p = write(d.path(), "h.pfm", b"PF\n2 2\n-1\n");
    assert!(matches!(
        io::read_pfm(&p),
        Err(CoreError::UnsupportedPixel { .. })
    ));
    let p = write(d.path(), "i.pfm", b"Pf\n99999999 99999999\n-1\n");
    assert_malformed(io::read_pfm(&p), "size", &p);
    assert!(matches!(
        io::read_pfm(d.path().join("missing.pfm")),
        Err(CoreError::Io { .. })
    ));
}

#[test]
fn pfm_big_endian_is_read() {
    let d = tempfile::tempdir().unwrap();
    let mut bytes = b"Pf\n2 1\n1.0\n".to_vec();
    bytes.extend_from_slice(&1.5f32.to_be_bytes());
    bytes.extend_from_slice(&(-2.0f32).to_be_bytes());
    let p = write(d.path(), "be.pfm", &bytes);
    let img = io::read_pfm(&p).unwrap();
    assert_eq!(img.row(0), &[1.5, -2.0]);
}

#[test]
fn pnm_errors() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "a.pgm", b"P7\n2 2\n255\n");
    assert_malformed(io::read_pnm(&p), "magic", &p);
    let p = write(d.path(), "b.pgm", b"P5\n2 2\n0\n");
    assert_malformed(io::read_pnm(&p), "maxval", &p);
    let p = write(d.path(), "c.pgm", b"P5\n2 2\n70000\n");
    assert_malformed(io::read_pnm(&p), "maxval", &p);
    let p = write(d.path(), "d.pgm", b"P5\n2 2\n255\n\x01\x02");
    assert!(matches!(
        io::read_pnm(&p),
        Err(CoreError::Truncated {
            expected: 4,
            got: 2,
            ..
        })
    ));
    let p = write(d.path(), "e.pgm", b"P5\n2 1\n1000\n\x00\x01\x03\xe9");
    assert_malformed(io::read_pnm(&p), "pixel data", &p); // 1001 > maxval 1000
    let p = write(d.path(), "f.pgm", b"P2\n2 2\n255\n1 2 3");
    assert!(matches!(
        io::read_pnm(&p),
        Err(CoreError::Truncated {
            expected: 4,
            got: 3,
            ..
        })
    ));
    let p = write(d.path(), "g.pgm", b"P5\n2 # comment\n1\n255\n\x01\x02");
    assert_eq!(
        io::read_pnm(&p).unwrap().size(),
        stereotype_core::Size::new(2, 1)
    );
    let p = write(d.path(), "h.pgm", b"P5\n2 1 255");
    assert_malformed(io::read_pnm(&p), "maxval", &p);
}

#[test]
fn png_and_jpeg_errors() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "a.png", b"\x89PNG\r\n\x1a\nnot really");
    assert!(io::read(&p).is_err());
    // A valid PNG cut in half.
    let full = d.path().join("full.png");
    io::save(
        &full,
        &Image::<u8>::from_fn(64, 64, |x, y| (x * y) as u8).view(),
    )
    .unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let p = write(d.path(), "cut.png", &bytes[..bytes.len() / 2]);
    let e = io::read(&p).unwrap_err();
    assert!(e.to_string().contains("cut.png"), "{e}");
    assert!(io::read_disparity_png(&p, None).is_err());
    let p = write(d.path(), "a.jpg", b"\xff\xd8\xff garbage");
    assert!(io::read(&p).unwrap_err().to_string().contains("a.jpg"));
    let p = write(d.path(), "a.tiff", b"");
    assert!(matches!(io::read(&p), Err(CoreError::UnknownFormat { .. })));
}

#[test]
fn writers_refuse_what_the_format_cannot_hold() {
    let d = tempfile::tempdir().unwrap();
    let f = Image::<f32>::new(3, 3);
    assert!(matches!(
        io::save(d.path().join("x.png"), &f.view()),
        Err(CoreError::UnsupportedPixel { .. })
    ));
    let g16 = Image::<u16>::new(3, 3);
    assert!(matches!(
        io::save(d.path().join("x.jpg"), &g16.view()),
        Err(CoreError::UnsupportedPixel { .. })
    ));
    let g8 = Image::<u8>::new(3, 3);
    assert!(matches!(
        io::save(d.path().join("x.pfm"), &g8.view()),
        Err(CoreError::UnsupportedPixel { .. })
    ));
    let bad = Image::<f32>::from_vec(2, 1, vec![-1.0, 3.0]).unwrap();
    let p = d.path().join("neg.png");
    assert!(matches!(
        io::write_disparity_png(&p, &bad.view(), 256.0),
        Err(CoreError::ValueOutOfRange { x: 0, .. })
    ));
    assert!(!p.exists(), "a failed write leaves no file behind");
    let big = Image::<f32>::from_vec(1, 1, vec![300.0]).unwrap();
    assert!(io::write_disparity_png(&p, &big.view(), 256.0).is_err());
    assert!(matches!(
        io::write_disparity_png(&p, &big.view(), 0.0),
        Err(CoreError::InvalidParam { .. })
    ));
    let rgb = Image::<[u8; 3]>::new(2, 2);
    let p = d.path().join("rgb.png");
    io::save(&p, &rgb.view()).unwrap();
    assert!(matches!(
        io::read_disparity_png(&p, None),
        Err(CoreError::UnsupportedPixel { .. })
    ));
}

#[test]
fn disparity_png_keeps_its_scale_and_invalid_pixels() {
    let d = tempfile::tempdir().unwrap();
    let disp = Image::<f32>::from_vec(4, 1, vec![f32::NAN, 0.0, 12.25, 100.5]).unwrap();
    let p = d.path().join("d.png");
    io::write_disparity_png(&p, &disp.view(), 64.0).unwrap();
    let back = io::load_disparity(&p, None).unwrap();
    assert!(back.row(0)[0].is_nan());
    assert_eq!(back.row(0)[1], 1.0 / 64.0); // a valid zero stays valid at the smallest code
    assert_eq!(&back.row(0)[2..], &[12.25, 100.5]);
}
