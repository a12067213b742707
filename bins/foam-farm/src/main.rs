use clap::Parser;

fn main() {
    let args = foam_farm::Args::parse();
    foam_cli::main_with("foam-farm", foam_cli::OnSignal::Exit, || {
        foam_farm::run(&args)
    });
}
