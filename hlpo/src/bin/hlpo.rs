//! `hlpo`: evaluate agents on ObjectNav-v1 datasets in the embedded
//! simulator, train their skills, run the whole chain.

fn main() -> std::process::ExitCode {
    hlpo::cli::main()
}
