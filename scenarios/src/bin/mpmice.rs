//! The `mpmice` binary: see `mpmice --help`.

fn main() {
    std::process::exit(mpmice_scenarios::cli::main_with(std::env::args()));
}
