//! `runs.partial.jsonl`: the journal of a sweep in progress, so that a sweep
//! interrupted (Ctrl-C, SIGKILL, a crash) keeps every run it finished and
//! `v2x sweep --resume` runs only the others.
//!
//! The first line identifies the sweep: `{"journal":"v2x-sweep","version":1,
//! "fingerprint":"<16 hex digits>","runs":N}`, the fingerprint a hash of the
//! scenario and grid texts (a check against resuming the wrong sweep, not a
//! security measure). Every other line is one finished run, in completion
//! order: `{"run":I,"cells":[["column","value"],...]}` (a failed run's cells
//! are its `error` column). A line is written whole with one `write` and no
//! user-space buffering, so at most the last line is torn; reading ignores a
//! last line that is incomplete or unparsable, and reopening for append cuts
//! it off first (a torn header: an empty journal).

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The journal's file name in the output folder.
pub const JOURNAL: &str = "runs.partial.jsonl";

/// One run's metric cells.
pub type Cells = Vec<(String, String)>;

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct Header {
    journal: String,
    version: u32,
    fingerprint: String,
    runs: usize,
}

#[derive(Debug, Serialize, Deserialize)]
struct Line {
    run: usize,
    cells: Cells,
}

/// The fingerprint of a sweep: FNV-1a (64 bits) over the scenario and grid
/// texts, each preceded by its length.
pub fn fingerprint(scenario_text: &str, grid_text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in [scenario_text, grid_text] {
        for b in (part.len() as u64)
            .to_le_bytes()
            .iter()
            .chain(part.as_bytes())
        {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// An open journal, appended to by the sweep's threads.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

impl Journal {
    /// Creates the journal of a new sweep in `dir`; refuses if one is there
    /// (an interrupted sweep: resume it or delete it).
    pub fn create(dir: &Path, fingerprint: &str, runs: usize) -> anyhow::Result<Self> {
        let path = dir.join(JOURNAL);
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    anyhow::anyhow!(
                        "{} holds an interrupted sweep: pass --resume to continue it, \
                         or delete it to start again",
                        path.display()
                    )
                } else {
                    anyhow::Error::new(e).context(format!("cannot create {}", path.display()))
                }
            })?;
        let header = Header {
            journal: "v2x-sweep".into(),
            version: 1,
            fingerprint: fingerprint.into(),
            runs,
        };
        file.write_all((serde_json::to_string(&header)? + "\n").as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Journal {
            path,
            file: Mutex::new(file),
        })
    }

    /// Opens the journal in `dir` of the same sweep (same fingerprint and
    /// number of runs) for appending, and returns the runs it holds. A torn
    /// last line is cut off; a run journaled twice keeps its first line.
    pub fn resume(
        dir: &Path,
        fingerprint: &str,
        runs: usize,
    ) -> anyhow::Result<(Self, BTreeMap<usize, Cells>)> {
        let path = dir.join(JOURNAL);
        let bytes = std::fs::read(&path).with_context(|| {
            format!(
                "cannot read {} (nothing to resume: the sweep finished or never started)",
                path.display()
            )
        })?;
        if !bytes.contains(&b'\n') {
            // Killed before its header was whole: nothing was run.
            std::fs::remove_file(&path)
                .with_context(|| format!("cannot remove {}", path.display()))?;
            return Ok((Self::create(dir, fingerprint, runs)?, BTreeMap::new()));
        }
        let (done, valid_len) =
            parse(&bytes, fingerprint, runs).with_context(|| format!("in {}", path.display()))?;
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        file.set_len(valid_len as u64)
            .with_context(|| format!("cannot truncate {}", path.display()))?;
        let mut file = file;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))?;
        Ok((
            Journal {
                path,
                file: Mutex::new(file),
            },
            done,
        ))
    }

    /// The runs the journal in `dir` of the same sweep holds, read only (a
    /// shard's, for `v2x sweep merge`).
    pub fn read(
        dir: &Path,
        fingerprint: &str,
        runs: usize,
    ) -> anyhow::Result<BTreeMap<usize, Cells>> {
        let path = dir.join(JOURNAL);
        let bytes =
            std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let (done, _) =
            parse(&bytes, fingerprint, runs).with_context(|| format!("in {}", path.display()))?;
        Ok(done)
    }

    /// Appends one finished run, written whole.
    pub fn append(&self, run: usize, cells: &Cells) -> anyhow::Result<()> {
        let line = serde_json::to_string(&Line {
            run,
            cells: cells.clone(),
        })? + "\n";
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        f.write_all(line.as_bytes())
            .with_context(|| format!("cannot append to {}", self.path.display()))
    }

    /// Removes the journal (the final files are in place).
    pub fn remove(self) -> anyhow::Result<()> {
        drop(self.file);
        std::fs::remove_file(&self.path)
            .with_context(|| format!("cannot remove {}", self.path.display()))
    }
}

/// The runs in a journal's bytes and the length of its valid prefix.
fn parse(
    bytes: &[u8],
    fingerprint: &str,
    runs: usize,
) -> anyhow::Result<(BTreeMap<usize, Cells>, usize)> {
    let mut lines = Vec::new();
    let mut start = 0;
    while let Some(n) = bytes[start..].iter().position(|&b| b == b'\n') {
        lines.push((start, &bytes[start..start + n]));
        start += n + 1;
    }
    // `bytes[start..]` is a torn line (no newline): ignored.
    let Some(&(_, first)) = lines.first() else {
        bail!("no header line: not a sweep journal");
    };
    let header: Header = serde_json::from_slice(first)
        .ok()
        .filter(|h: &Header| h.journal == "v2x-sweep")
        .context("the first line is not a sweep journal header")?;
    if header.version != 1 {
        bail!("journal version {} (this v2x reads 1)", header.version);
    }
    if header.fingerprint != fingerprint || header.runs != runs {
        bail!(
            "the journal belongs to a different grid or scenario (fingerprint {}, {} runs; \
             this sweep: {fingerprint}, {runs} runs): resume with the same --scenario and \
             --grid files, or delete it to start again",
            header.fingerprint,
            header.runs
        );
    }
    let mut done = BTreeMap::new();
    let mut valid_len = first.len() + 1;
    let last = lines.len() - 1;
    for (i, &(at, line)) in lines.iter().enumerate().skip(1) {
        match serde_json::from_slice::<Line>(line) {
            Ok(l) if l.run < runs => {
                done.entry(l.run).or_insert(l.cells);
                valid_len = at + line.len() + 1;
            }
            Ok(l) => bail!("line {}: run {} of a {runs}-run sweep", i + 1, l.run),
            // A complete last line can still be torn (killed mid-write after
            // an earlier, partial write).
            Err(_) if i == last => {}
            Err(e) => bail!("line {} is corrupt: {e}", i + 1),
        }
    }
    Ok((done, valid_len))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torn_last_line_is_ignored_and_header_checked() {
        let dir = tempfile::tempdir().unwrap();
        let fp = fingerprint("s", "g");
        let j = Journal::create(dir.path(), &fp, 3).unwrap();
        j.append(2, &vec![("a".into(), "1".into())]).unwrap();
        j.append(0, &vec![("error".into(), "x \"y\"\n".into())])
            .unwrap();
        drop(j);
        let path = dir.path().join(JOURNAL);
        let mut bytes = std::fs::read(&path).unwrap();
        let whole = bytes.len();
        bytes.extend_from_slice(b"{\"run\":1,\"ce");
        std::fs::write(&path, &bytes).unwrap();
        assert!(Journal::create(dir.path(), &fp, 3).is_err(), "clobbered");

        let (j, done) = Journal::resume(dir.path(), &fp, 3).unwrap();
        assert_eq!(done.keys().copied().collect::<Vec<_>>(), [0, 2]);
        assert_eq!(done[&0][0].1, "x \"y\"\n");
        assert_eq!(std::fs::metadata(&path).unwrap().len(), whole as u64);
        j.append(1, &vec![]).unwrap();
        drop(j);
        let (_, done) = Journal::resume(dir.path(), &fp, 3).unwrap();
        assert_eq!(done.len(), 3);

        for (other_fp, runs) in [(fingerprint("s", "g2"), 3), (fp.clone(), 4)] {
            let err = Journal::resume(dir.path(), &other_fp, runs).unwrap_err();
            assert!(format!("{err:#}").contains("different grid"), "{err:#}");
        }
        std::fs::write(&path, b"{\"run\":1}\n").unwrap();
        assert!(Journal::resume(dir.path(), &fp, 3).is_err());
        std::fs::write(&path, b"{\"journal\":\"v2x-sw").unwrap();
        let (_, done) = Journal::resume(dir.path(), &fp, 3).unwrap();
        assert!(done.is_empty(), "a torn header is an empty journal");
        assert!(Journal::resume(dir.path(), &fp, 3).unwrap().1.is_empty());
        assert_ne!(fingerprint("ab", "c"), fingerprint("a", "bc"));
    }
}
