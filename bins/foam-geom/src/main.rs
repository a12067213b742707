use clap::Parser;

fn main() {
    let args = foam_geom::Args::parse();
    foam_cli::main_with("foam-geom", foam_cli::OnSignal::Exit, || {
        foam_geom::run(&args)
    });
}
