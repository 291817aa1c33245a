use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    // SAFETY: the first thing main does: no other thread exists yet, and no GPU device (which
    // reads the variable) has been created.
    unsafe {
        birdseye::gpu::software::choose_workers();
    }
    let args = cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let message = e.to_string();
            eprintln!("error: {message}");
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                // A cause the message already quotes is not printed again.
                let cause = s.to_string();
                if !message.contains(&cause) {
                    eprintln!("  caused by: {cause}");
                }
                source = s.source();
            }
            ExitCode::FAILURE
        }
    }
}
