//! `drape verify`: read recordings back with Rerun's decoder and report what they hold.

use super::{Failure, VerifyArgs};
use crate::record::read::Recording;

pub fn verify(args: VerifyArgs) -> Result<(), Failure> {
    let mut bad = 0;
    for f in &args.files {
        match Recording::read(f) {
            Ok(r) => {
                let frames = r.last_frame().map_or("none".to_owned(), |l| l.to_string());
                outln!(
                    "{}: ok, {} entities, last frame {frames}, {} messages, blueprint {}",
                    f.display(),
                    r.entities.len(),
                    r.messages,
                    if r.blueprint_entities.is_empty() { "missing" } else { "present" }
                );
            }
            Err(e) => {
                bad += 1;
                eprintln!("{}: INVALID: {e:#}", f.display());
            }
        }
    }
    if bad > 0 {
        return Err(Failure::Other(anyhow::anyhow!("{bad} recording(s) are not valid")));
    }
    Ok(())
}
