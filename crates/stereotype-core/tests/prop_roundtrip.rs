//! Property tests: file round trips are exact; nested views read the owner's pixels.

use proptest::prelude::*;
use stereotype_core::{Image, Rect, io};
use stereotype_testkit::strategies::image;

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn pfm_round_trip(img in image(24, prop_oneof![any::<f32>().prop_filter("finite", |v| v.is_finite()), Just(f32::INFINITY)])) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.pfm");
        io::save(&p, &img.view()).unwrap();
        let back = io::read_pfm(&p).unwrap();
        prop_assert_eq!(back, img);
    }

    #[test]
    fn png_round_trip_8_and_16(g8 in image(24, any::<u8>()), g16 in image(24, any::<u16>()), rgb in image(16, any::<[u8; 3]>())) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.png");
        io::save(&p, &g8.view()).unwrap();
        prop_assert_eq!(io::read(&p).unwrap(), io::DynImage::Gray8(g8));
        io::save(&p, &g16.view()).unwrap();
        prop_assert_eq!(io::read(&p).unwrap(), io::DynImage::Gray16(g16));
        io::save(&p, &rgb.view()).unwrap();
        prop_assert_eq!(io::read(&p).unwrap(), io::DynImage::Rgb8(rgb));
    }

    #[test]
    fn pgm_ppm_round_trip(g8 in image(24, any::<u8>()), g16 in image(24, any::<u16>()), rgb16 in image(16, any::<[u16; 3]>())) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.pgm");
        io::save(&p, &g8.view()).unwrap();
        prop_assert_eq!(io::read(&p).unwrap(), io::DynImage::Gray8(g8));
        io::save(&p, &g16.view()).unwrap();
        prop_assert_eq!(io::read(&p).unwrap(), io::DynImage::Gray16(g16));
        let p = d.path().join("x.ppm");
        io::save(&p, &rgb16.view()).unwrap();
        prop_assert_eq!(io::read(&p).unwrap(), io::DynImage::Rgb16(rgb16));
    }

    #[test]
    fn disparity_png_round_trip_is_the_rounded_code(img in image(24, prop_oneof![0.0f32..255.0, Just(f32::NAN)])) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("d.png");
        io::save_disparity(&p, &img.view(), 256.0).unwrap();
        let back = io::load_disparity(&p, None).unwrap();
        for (a, b) in img.rows().flatten().zip(back.rows().flatten()) {
            // Stored as round(d · 256), with a valid zero code lifted to 1 (documented).
            if a.is_nan() { prop_assert!(b.is_nan()); } else {
                let code = (f64::from(*a) * 256.0).round().max(1.0);
                prop_assert_eq!(f64::from(*b), code / 256.0);
            }
        }
    }

    #[test]
    fn nested_views_read_the_owner(
        (w, h) in (1usize..40, 1usize..40),
        pad in 0usize..5,
        a in (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0),
        b in (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0),
    ) {
        let mut img = Image::<u16>::with_row_padding(w, h, pad);
        for y in 0..h { for x in 0..w { *img.get_mut(x, y).unwrap() = (y * 100 + x) as u16; } }
        let pick = |(fx, fy, fw, fh): (f64, f64, f64, f64), w: usize, h: usize| {
            let x = (fx * w as f64) as usize; let y = (fy * h as f64) as usize;
            Rect::new(x, y, ((w - x) as f64 * fw) as usize, ((h - y) as f64 * fh) as usize)
        };
        let r1 = pick(a, w, h);
        let v1 = img.view().sub(r1).unwrap();
        let r2 = pick(b, r1.width, r1.height);
        let v2 = v1.sub(r2).unwrap();
        for y in 0..r2.height { for x in 0..r2.width {
            prop_assert_eq!(v2.get(x, y), img.get(r1.x + r2.x + x, r1.y + r2.y + y));
        }}
        prop_assert!(v2.get(r2.width, 0).is_none());
        prop_assert!(v1.sub(Rect::new(0, 0, r1.width + 1, 1)).is_err());
        // The same through mutable views: writing via the nested view changes the owner.
        let mut owner = img.clone();
        {
            let mut m1 = owner.view_mut();
            let mut m1 = m1.sub_mut(r1).unwrap();
            let mut m2 = m1.sub_mut(r2).unwrap();
            m2.fill(u16::MAX);
        }
        for y in 0..h { for x in 0..w {
            let inside = x >= r1.x + r2.x && x < r1.x + r2.x + r2.width && y >= r1.y + r2.y && y < r1.y + r2.y + r2.height;
            prop_assert_eq!(*owner.get(x, y).unwrap() == u16::MAX, inside);
        }}
    }
}
