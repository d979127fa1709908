//! The commands. Each takes its clap arguments, runs the library, and turns errors
//! into messages.

pub mod accuracy;
pub mod bench;
pub mod cg;
pub mod collide;
pub mod compare;
pub mod failure;
pub mod fit;
pub mod outdir;
pub mod run;
pub mod slurm;
pub mod table;
pub mod task;
