//! `solid-server`: the state-based peridynamics (LPS) of [`solid_server`] behind the
//! continua protocol.

mod serve;

fn main() -> std::process::ExitCode {
    serve::main(
        env!("CARGO_PKG_NAME"),
        solid_server::kernel::ForceModel::Lps,
    )
}
