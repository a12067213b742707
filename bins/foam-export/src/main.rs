use clap::Parser;

fn main() {
    let args = foam_export::Args::parse();
    foam_cli::main_with("foam-export", foam_cli::OnSignal::Exit, || {
        foam_export::run(&args)
    });
}
