//! One module per subcommand: `Args` (clap derive) and `run(args)`.

pub mod bench;
pub mod calibrate;
pub mod convert;
pub mod dataset;
pub mod demo;
pub mod detect;
pub mod disparity;
pub mod eval;
pub mod eval_hands;
pub mod eval_stereo;
pub mod eval_typing;
pub mod find_object;
pub mod hands;
pub mod info;
pub mod layout;
pub mod learn_session;
pub mod match_cmd;
pub mod rectify;
pub mod simulate;
pub mod train;
pub mod type_cmd;
pub mod undistort;
