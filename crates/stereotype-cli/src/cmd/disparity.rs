//! `stereotype disparity`: a rectified pair in, a disparity map (PFM / 16-bit PNG), a colour
//! PNG and a PLY point cloud out. Also home of the matcher flags shared with `eval stereo` and
//! `bench stereo`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_core::color::gray_from_rgb;
use stereotype_core::colormap::{ColorRange, colorize_disparity};
use stereotype_core::{Image, ImageView, ImageViewMut, Rgb8, io};
use stereotype_stereo::cpu::Isa;
use stereotype_stereo::output::{self, q_matrix};
use stereotype_stereo::post::RightDisparities;
use stereotype_stereo::{
    BlockMatchParams, BlockMatcher, CostKind, Prefilter, SgmMatcher, SgmParams, SgmPaths,
    StereoError,
};

use crate::util::check_output;

/// Matching algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Algo {
    /// Block matching (OpenCV StereoBM semantics).
    Bm,
    /// Semi-global matching.
    Sgm,
}

/// SGM cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Cost {
    /// 9×7 census, Hamming distance.
    Census,
    /// Birchfield–Tomasi.
    Bt,
}

/// BM prefilter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PrefilterArg {
    /// Horizontal Sobel (OpenCV default).
    Xsobel,
    /// Normalised response (9×9).
    Norm,
}

/// The instruction-set level of the matcher's kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum IsaArg {
    /// The best this CPU has.
    Best,
    /// Portable Rust only (the reference kernels).
    Scalar,
    /// SSE4.1.
    Sse41,
    /// AVX2.
    Avx2,
    /// AVX-512 (F, BW, VL).
    Avx512,
}

/// BM: the right disparities of the left–right check.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LrRightArg {
    /// The right image's own winner over every cost.
    All,
    /// The lowest-cost left winner landing on each right pixel (OpenCV's rule).
    Winners,
}

/// The matcher flags shared by `disparity`, `eval stereo` and `bench stereo`. Defaults are
/// the `eval stereo` protocol (shared/tools/opencv_stereo_eval.py): BM block 15, uniqueness 15,
/// texture 10, speckle 100 px within 2/16 px (OpenCV BM's speckleRange 2 on 16× values); SGM
/// uniqueness 10, speckle 100 px within 2 px, 3×3 median, left–right tolerance 1 px.
#[derive(Debug, Clone, clap::Args)]
pub struct MatcherArgs {
    /// Algorithm.
    #[arg(long, value_enum, default_value_t = Algo::Sgm)]
    pub algo: Algo,
    /// Number of disparities (rounded up to a multiple of 16).
    #[arg(long)]
    pub ndisp: Option<u32>,
    /// Smallest disparity, px.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub min_disp: i32,
    /// BM window side (odd, 5..=255).
    #[arg(long, default_value_t = 15)]
    pub block: u32,
    /// SGM paths: 3 (L, R, top), 4 (axes), 5 (one pass), 8 (two passes).
    #[arg(long, default_value_t = 5)]
    pub paths: u32,
    /// SGM matching cost.
    #[arg(long, value_enum, default_value_t = Cost::Census)]
    pub cost: Cost,
    /// SGM small-step penalty (cost units).
    #[arg(long, default_value_t = 10)]
    pub p1: u32,
    /// SGM large-jump penalty (cost units).
    #[arg(long, default_value_t = 120)]
    pub p2: u32,
    /// Lower P2 across intensity edges.
    #[arg(long)]
    pub adaptive_p2: bool,
    /// Uniqueness ratio, percent (default: 15 BM, 10 SGM).
    #[arg(long)]
    pub uniqueness: Option<u32>,
    /// Left–right check tolerance, px.
    #[arg(long, default_value_t = 1, conflicts_with = "no_lr")]
    pub lr: u32,
    /// No left–right check.
    #[arg(long)]
    pub no_lr: bool,
    /// BM: what the left–right check compares with.
    #[arg(long, value_enum, default_value_t = LrRightArg::Winners)]
    pub lr_right: LrRightArg,
    /// Largest speckle removed, px (0: off).
    #[arg(long, default_value_t = 100)]
    pub speckle_window: u32,
    /// Largest disparity step inside a speckle, px (default: 0.125 BM, 2 SGM).
    #[arg(long)]
    pub speckle_range: Option<f32>,
    /// SGM: no 3×3 median.
    #[arg(long)]
    pub no_median: bool,
    /// Fill holes along rows with the farther neighbour (SGM; dense output).
    #[arg(long)]
    pub fill: bool,
    /// BM texture threshold.
    #[arg(long, default_value_t = 10)]
    pub texture: u32,
    /// BM prefilter.
    #[arg(long, value_enum, default_value_t = PrefilterArg::Xsobel)]
    pub prefilter: PrefilterArg,
    /// BM prefilter cap (1..=63).
    #[arg(long, default_value_t = 31)]
    pub prefilter_cap: u32,
    /// No sub-pixel refinement.
    #[arg(long)]
    pub no_subpixel: bool,
    /// BM: leave the left border band invalid as OpenCV does (default: match it with the
    /// disparities that fit).
    #[arg(long)]
    pub opencv_border: bool,
    /// Kernel instruction set (every level gives the same output; for timing comparisons).
    #[arg(long, value_enum, default_value_t = IsaArg::Best)]
    pub isa: IsaArg,
}

/// A built matcher of either kind.
pub enum Matcher {
    /// Block matching.
    Bm(BlockMatcher),
    /// SGM.
    Sgm(SgmMatcher),
}

impl Matcher {
    /// Matches a grey pair.
    pub fn compute(
        &mut self,
        l: &ImageView<'_, u8>,
        r: &ImageView<'_, u8>,
        out: &mut ImageViewMut<'_, f32>,
    ) -> Result<(), StereoError> {
        match self {
            Self::Bm(m) => m.compute(l, r, out),
            Self::Sgm(m) => m.compute(l, r, out),
        }
    }
}

/// `flag = value` error text for a parameter name from the library.
fn flag_of(name: &str) -> &str {
    match name {
        "num_disparities" => "--ndisp",
        "min_disparity" => "--min-disp",
        "block_size" => "--block",
        "p1" => "--p1",
        "p2" => "--p2",
        "uniqueness_ratio" => "--uniqueness",
        "speckle_range_px" => "--speckle-range",
        "prefilter_cap" => "--prefilter-cap",
        "lr_max_diff" => "--lr",
        _ => name,
    }
}

fn with_flag(e: StereoError) -> anyhow::Error {
    if let StereoError::InvalidParam { name, .. } = &e {
        let flag = flag_of(name);
        return anyhow::anyhow!("{flag}: {e}");
    }
    anyhow::Error::new(e)
}

impl MatcherArgs {
    /// The number of disparities for a scene whose own value is `scene_ndisp`, rounded up to 16.
    pub fn ndisp_or(&self, scene_ndisp: u32) -> u32 {
        self.ndisp.unwrap_or(scene_ndisp).div_ceil(16) * 16
    }

    /// Typed BM parameters.
    pub fn bm_params(&self, ndisp: u32) -> BlockMatchParams {
        BlockMatchParams {
            min_disparity: self.min_disp,
            num_disparities: ndisp,
            block_size: self.block,
            prefilter: match self.prefilter {
                PrefilterArg::Xsobel => Prefilter::XSobel,
                PrefilterArg::Norm => Prefilter::NormalizedResponse { size: 9 },
            },
            prefilter_cap: self.prefilter_cap,
            texture_threshold: self.texture,
            uniqueness_ratio: self.uniqueness.unwrap_or(15),
            speckle_window_size: self.speckle_window,
            speckle_range_px: self.speckle_range.unwrap_or(0.125),
            lr_max_diff: (!self.no_lr).then_some(self.lr),
            lr_right: match self.lr_right {
                LrRightArg::All => RightDisparities::AllCosts,
                LrRightArg::Winners => RightDisparities::LeftWinners,
            },
            subpixel: !self.no_subpixel,
            match_left_border: !self.opencv_border,
        }
    }

    /// Typed SGM parameters.
    ///
    /// # Errors
    /// `--paths` is not 3, 4, 5 or 8.
    pub fn sgm_params(&self, ndisp: u32) -> anyhow::Result<SgmParams> {
        let paths = match self.paths {
            3 => SgmPaths::Three,
            4 => SgmPaths::Four,
            5 => SgmPaths::Five,
            8 => SgmPaths::Eight,
            p => bail!("--paths = {p}: expected 3, 4, 5 or 8"),
        };
        Ok(SgmParams {
            min_disparity: self.min_disp,
            num_disparities: ndisp,
            cost: match self.cost {
                Cost::Census => CostKind::Census,
                Cost::Bt => CostKind::Bt,
            },
            p1: self.p1,
            p2: self.p2,
            adaptive_p2: self.adaptive_p2,
            paths,
            uniqueness_ratio: self.uniqueness.unwrap_or(10),
            subpixel: !self.no_subpixel,
            lr_max_diff: (!self.no_lr).then_some(self.lr),
            median: !self.no_median,
            speckle_window_size: self.speckle_window,
            speckle_range_px: self.speckle_range.unwrap_or(2.0),
            fill_holes: self.fill,
        })
    }

    /// Builds the matcher for `ndisp` disparities.
    ///
    /// # Errors
    /// Invalid parameters, reported with the flag name.
    pub fn build(&self, ndisp: u32) -> anyhow::Result<Matcher> {
        let isa = match self.isa {
            IsaArg::Best => stereotype_stereo::cpu::isa(),
            IsaArg::Scalar => Isa::Scalar,
            IsaArg::Sse41 => Isa::Sse41,
            IsaArg::Avx2 => Isa::Avx2,
            IsaArg::Avx512 => Isa::Avx512,
        };
        let isa_err = |e: StereoError| anyhow::anyhow!("--isa: {e}");
        Ok(match self.algo {
            Algo::Bm => Matcher::Bm(
                BlockMatcher::new(self.bm_params(ndisp))
                    .map_err(with_flag)?
                    .with_isa(isa)
                    .map_err(isa_err)?,
            ),
            Algo::Sgm => Matcher::Sgm(
                SgmMatcher::new(self.sgm_params(ndisp)?)
                    .map_err(with_flag)?
                    .with_isa(isa)
                    .map_err(isa_err)?,
            ),
        })
    }

    /// A short description for tables.
    pub fn label(&self) -> String {
        match self.algo {
            Algo::Bm => format!("bm block {}", self.block),
            Algo::Sgm => format!(
                "sgm {} paths{}",
                self.paths,
                if self.fill { " +fill" } else { "" }
            ),
        }
    }
}

/// Compute a disparity map from a rectified pair.
///
/// The left image is the reference; disparity d = x_left − x_right in pixels, NaN (PFM) or
/// 0 (PNG) where there is no output. Colour inputs are converted to grey.
///
/// Examples:
///   stereotype disparity left.png right.png --algo sgm --ndisp 128 --out disp.pfm --color disp.png
///   stereotype disparity left.png right.png --algo bm --block 15 --out disp.png
///   stereotype disparity l.png r.png --ply cloud.ply --focal 1038 --baseline 176.25 --doffs 53.27
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Rectified left image.
    left: PathBuf,
    /// Rectified right image.
    right: PathBuf,
    /// Rectify the pair with this rig first (OpenCV FileStorage YAML; R1 R2 P1 P2 Q used when
    /// present, else computed with alpha 0); its Q then gives the PLY points.
    #[arg(long)]
    rig: Option<PathBuf>,
    #[command(flatten)]
    matcher: MatcherArgs,
    /// Disparity output: .pfm (float, NaN invalid) or .png (16-bit, value = 256·d, 0 invalid).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Colour-mapped disparity PNG (turbo, black = invalid).
    #[arg(long)]
    color: Option<PathBuf>,
    /// Binary PLY point cloud with the left image's colours (needs --rig, --focal and
    /// --baseline, or --q).
    #[arg(long)]
    ply: Option<PathBuf>,
    /// Focal length, px (for --ply).
    #[arg(long)]
    focal: Option<f64>,
    /// Baseline, mm (for --ply).
    #[arg(long)]
    baseline: Option<f64>,
    /// Principal point x, px (default: image centre).
    #[arg(long)]
    cx: Option<f64>,
    /// Principal point y, px (default: image centre).
    #[arg(long)]
    cy: Option<f64>,
    /// cx_right − cx_left, px.
    #[arg(long, default_value_t = 0.0)]
    doffs: f64,
    /// A full 4×4 Q matrix, 16 comma-separated numbers, row major (instead of --focal etc.).
    #[arg(long, value_delimiter = ',', num_args = 16, allow_hyphen_values = true)]
    q: Option<Vec<f64>>,
    /// Largest depth kept in the PLY, mm.
    #[arg(long, default_value_t = 1e5)]
    max_depth: f64,
    /// Match even when the rows of the pair do not correspond (by default the vertical offset
    /// of matched patches is measured first, and a pair more than 1 px off is refused).
    #[arg(long)]
    no_row_check: bool,
    /// Overwrite existing outputs.
    #[arg(long)]
    force: bool,
}

/// A rectified RGB pair and the rig's reprojection matrix `Q`.
type RectifiedPair = (Image<Rgb8>, Image<Rgb8>, [[f64; 4]; 4]);

/// Rectifies an RGB pair with a rig file; returns the rectified pair and the rig's `Q`.
fn rectify_with_rig(
    path: &std::path::Path,
    l: &Image<Rgb8>,
    r: &Image<Rgb8>,
) -> anyhow::Result<RectifiedPair> {
    use stereotype_calib::files::read_rig;
    use stereotype_calib::{FixedMap, RectifyParams, rectify_map, remap_fixed_rgb, stereo_rectify};
    let rig = read_rig(path).with_context(|| format!("reading rig {}", path.display()))?;
    for (img, which) in [(l, "left"), (r, "right")] {
        if img.size() != rig.image_size {
            bail!(
                "the {which} image is {}, but the rig was calibrated at {}",
                img.size(),
                rig.image_size
            );
        }
    }
    let rect = match rig.rectification {
        Some(x) => x,
        None => stereo_rectify(
            &rig.left,
            &rig.right,
            &rig.right_from_left,
            rig.image_size,
            &RectifyParams {
                alpha: Some(0.0),
                ..Default::default()
            },
        )?,
    };
    let mut out = Vec::new();
    for (img, cam, rr, p) in [
        (l, &rig.left, &rect.r1, &rect.p1),
        (r, &rig.right, &rect.r2, &rect.p2),
    ] {
        let k = p.fixed_view::<3, 3>(0, 0).into_owned();
        let map = FixedMap::from_map(&rectify_map(cam, rr, &k, rect.size)?);
        let mut o = Image::<Rgb8>::new(rect.size.width, rect.size.height);
        remap_fixed_rgb(&img.view(), &map, &mut o.view_mut(), [0, 0, 0])?;
        out.push(o);
    }
    let q = std::array::from_fn(|i| std::array::from_fn(|j| rect.q[(i, j)]));
    let rr = out.pop().context("rectified right")?;
    let lr = out.pop().context("rectified left")?;
    Ok((lr, rr, q))
}

/// Runs `stereotype disparity`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if a.out.is_none() && a.color.is_none() && a.ply.is_none() {
        bail!("nothing to write: give --out, --color and/or --ply");
    }
    for p in [&a.out, &a.color, &a.ply].into_iter().flatten() {
        check_output(p, a.force)?;
    }
    let mut left_rgb =
        io::read_rgb8(&a.left).with_context(|| format!("reading {}", a.left.display()))?;
    let mut right_rgb =
        io::read_rgb8(&a.right).with_context(|| format!("reading {}", a.right.display()))?;
    let mut rig_q = None;
    if let Some(rig) = &a.rig {
        let (lr, rr, q) = rectify_with_rig(rig, &left_rgb, &right_rgb)?;
        (left_rgb, right_rgb, rig_q) = (lr, rr, Some(q));
    }
    let l = gray_from_rgb(&left_rgb.view());
    let r = gray_from_rgb(&right_rgb.view());
    if !a.no_row_check {
        let mut checker = stereotype_stereo::RowAlignmentChecker::new(Default::default())?;
        let alignment = checker.measure(&l.view(), &r.view())?;
        if let Err(e) = alignment.check() {
            let hint = if a.rig.is_some() {
                "the rig does not rectify this pair: is it the rig of these cameras, left and right the right way round?"
            } else {
                "rectify it first (--rig rig.yaml), or pass --no-row-check to match anyway"
            };
            bail!(
                "{} and {} are not a rectified pair: {e}; {hint}",
                a.left.display(),
                a.right.display()
            );
        }
    }
    let nd = a.matcher.ndisp_or(64);
    let mut m = a.matcher.build(nd)?;
    let mut disp = Image::filled(l.width(), l.height(), f32::NAN);
    m.compute(&l.view(), &r.view(), &mut disp.view_mut())
        .map_err(with_flag)?;
    if let Some(p) = &a.out {
        io::save_disparity(p, &disp.view(), 256.0)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.color {
        let c = colorize_disparity(
            &disp.view(),
            ColorRange {
                min: Some(a.matcher.min_disp as f32),
                max: Some((a.matcher.min_disp + nd as i32) as f32),
            },
        );
        io::save(p, &c.view()).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.ply {
        let q = if let Some(v) = &a.q {
            std::array::from_fn(|i| std::array::from_fn(|j| v[i * 4 + j]))
        } else if let (Some(q), None) = (rig_q, a.focal) {
            q
        } else {
            let (Some(f), Some(b)) = (a.focal, a.baseline) else {
                bail!("--ply needs --focal and --baseline (or --q)");
            };
            let cx = a.cx.unwrap_or((l.width() as f64 - 1.0) / 2.0);
            let cy = a.cy.unwrap_or((l.height() as f64 - 1.0) / 2.0);
            q_matrix(f, cx, cy, b, a.doffs)
        };
        let pts = output::points_from_disparity(&disp.view(), &q, a.max_depth);
        let file = std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?;
        output::write_ply(std::io::BufWriter::new(file), &pts, &left_rgb.view())
            .with_context(|| format!("writing {}", p.display()))?;
        eprintln!("{}: {} points", p.display(), pts.len());
    }
    let valid = disp.rows().flatten().filter(|v| v.is_finite()).count();
    println!(
        "{}x{} {}: {:.1}% of pixels with a disparity",
        l.width(),
        l.height(),
        a.matcher.label(),
        100.0 * valid as f64 / (l.width() * l.height()).max(1) as f64
    );
    Ok(())
}
