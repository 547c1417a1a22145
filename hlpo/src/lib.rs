//! `hlpo`: the command over the simulator (`sim`), the agents and the
//! evaluator (`agents`), the trainer (`hlpo-rl`) and the chain
//! (`pipeline`). Everything it does is in [`cli`]; the binary is one call.

pub mod cli;
