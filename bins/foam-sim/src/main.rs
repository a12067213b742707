use clap::Parser;

fn main() {
    let args = foam_sim::Args::parse();
    foam_cli::main_with("foam-sim", foam_cli::OnSignal::Note, || {
        foam_sim::run(&args)
    });
}
