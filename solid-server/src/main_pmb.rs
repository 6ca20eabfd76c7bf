//! `solid-server-pmb`: the bond-based peridynamics (PMB) of [`solid_server`] behind the
//! continua protocol, a second solid build to swap in for `solid-server`: same protocol,
//! fields and capabilities, another force state
//! ([`solid_server::kernel::ForceModel::BondBased`]).

mod serve;

fn main() -> std::process::ExitCode {
    serve::main(
        "solid-server-pmb",
        solid_server::kernel::ForceModel::BondBased,
    )
}
