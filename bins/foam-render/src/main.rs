use clap::Parser;

fn main() {
    let args = foam_render::Args::parse();
    foam_cli::main_with("foam-render", foam_cli::OnSignal::Exit, || {
        foam_render::run(&args)
    });
}
