use clap::Parser;

fn main() {
    let args = foam_sheet::Args::parse();
    foam_cli::main_with("foam-sheet", foam_cli::OnSignal::Exit, || {
        foam_sheet::run(&args)
    });
}
