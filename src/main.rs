//! The `gyrofuse` command line. For now it only reports its version; the commands arrive
//! with the I/O layer.

fn main() {
    let arg = std::env::args().nth(1);
    match arg.as_deref() {
        None | Some("--version") | Some("-V") | Some("version") => {
            println!("gyrofuse {}", env!("CARGO_PKG_VERSION"));
        }
        Some(other) => {
            eprintln!(
                "gyrofuse {}: unknown command '{other}' (only --version exists so far)",
                env!("CARGO_PKG_VERSION")
            );
            std::process::exit(2);
        }
    }
}
