//! The `quadtail` binary: [`quadtail_cli::main_with`] on the process's
//! arguments and streams.

fn main() {
    let code = quadtail_cli::main_with(
        std::env::args_os(),
        &mut std::io::stdout().lock(),
        &mut std::io::stderr(),
    );
    std::process::exit(code);
}
