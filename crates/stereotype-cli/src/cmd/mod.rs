//! One module per subcommand: `Args` (clap derive) and `run(args)`.

pub mod convert;
pub mod info;
