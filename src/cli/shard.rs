//! `--shard K/N`: one machine's share of a sorted list of scenes, for job arrays (GitHub Actions matrices,
//! Slurm `sbatch --array`, ...).
//!
//! The rule is round-robin over the sorted list: item `i` (0-based) belongs to shard `i mod N + 1`. Every
//! machine sorts the same list the same way, so shards 1..=N together hold every item exactly once, and
//! neighbours in the list (often scenes of one size) are spread over the machines.
//!
//! Without `--shard`, the share is read from the environment of a job array when one is present:
//!
//! | variables | meaning |
//! |-----------|---------|
//! | `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT` (and `SLURM_ARRAY_TASK_MIN`, default 0) | Slurm: shard `ID - MIN + 1` of `COUNT` |
//! | `DRAPE_SHARD_INDEX`, `DRAPE_SHARD_COUNT` | any other engine: shard `INDEX` (1-based) of `COUNT` |

use super::Failure;

/// Share `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which share, 1..=count.
    pub index: usize,
    /// How many shares.
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` with 1 <= K <= N; `what` names the argument or variable in the message.
    pub fn parse(spec: &str, what: &str) -> Result<Shard, Failure> {
        let bad = |why: &str| {
            Failure::Input(format!("{what}: {why} in \"{spec}\"; give K/N with whole numbers 1 <= K <= N, e.g. 2/4"))
        };
        let (k, n) = spec.trim().split_once('/').ok_or_else(|| bad("no `/`"))?;
        let k: usize = k.trim().parse().map_err(|_| bad("K is not a whole number"))?;
        let n: usize = n.trim().parse().map_err(|_| bad("N is not a whole number"))?;
        if n == 0 {
            return Err(bad("N is 0"));
        }
        if k == 0 || k > n {
            return Err(bad(&format!("K must be between 1 and {n}")));
        }
        Ok(Shard { index: k, count: n })
    }

    /// The shard asked for: `--shard` when given, else a job array's variables, else none (everything).
    pub fn from_args_or_env(arg: Option<&str>) -> Result<Option<(Shard, String)>, Failure> {
        Self::resolve(arg, |name| std::env::var(name).ok())
    }

    /// [`Shard::from_args_or_env`] with the environment given as a function (for tests).
    pub fn resolve(
        arg: Option<&str>,
        env: impl Fn(&str) -> Option<String>,
    ) -> Result<Option<(Shard, String)>, Failure> {
        if let Some(spec) = arg {
            return Ok(Some((Shard::parse(spec, "--shard")?, "--shard".into())));
        }
        if let (Some(id), Some(count)) = (env("SLURM_ARRAY_TASK_ID"), env("SLURM_ARRAY_TASK_COUNT")) {
            let min = env("SLURM_ARRAY_TASK_MIN").unwrap_or_else(|| "0".into());
            let what = "SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT (with SLURM_ARRAY_TASK_MIN)";
            let number = |name: &str, v: &str| {
                v.trim().parse::<usize>().map_err(|_| {
                    Failure::Input(format!("{name}: \"{v}\" is not a whole number (drape reads it as a job array)"))
                })
            };
            let (id, min) = (number("SLURM_ARRAY_TASK_ID", &id)?, number("SLURM_ARRAY_TASK_MIN", &min)?);
            let k = (id + 1).checked_sub(min).ok_or_else(|| {
                Failure::Input(format!("SLURM_ARRAY_TASK_ID: {id} is below SLURM_ARRAY_TASK_MIN {min}"))
            })?;
            return Ok(Some((Shard::parse(&format!("{k}/{count}"), what)?, what.into())));
        }
        if let (Some(k), Some(n)) = (env("DRAPE_SHARD_INDEX"), env("DRAPE_SHARD_COUNT")) {
            let what = "DRAPE_SHARD_INDEX/DRAPE_SHARD_COUNT";
            return Ok(Some((Shard::parse(&format!("{}/{}", k.trim(), n.trim()), what)?, what.into())));
        }
        Ok(None)
    }

    /// Whether item `i` (0-based, of the sorted list) is this shard's.
    pub fn holds(&self, i: usize) -> bool {
        i % self.count + 1 == self.index
    }

    /// This shard's items of a sorted list.
    pub fn select<T: Clone>(&self, sorted: &[T]) -> Vec<T> {
        sorted.iter().enumerate().filter(|(i, _)| self.holds(*i)).map(|(_, t)| t.clone()).collect()
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| pairs.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
    }

    #[test]
    fn shards_cover_every_item_exactly_once() {
        let items: Vec<usize> = (0..23).collect();
        for n in 1..=9 {
            let mut seen = vec![0; items.len()];
            for k in 1..=n {
                for i in (Shard { index: k, count: n }).select(&items) {
                    seen[i] += 1;
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "N = {n}: {seen:?}");
        }
    }

    #[test]
    fn bad_specs_are_bad_input() {
        for spec in ["0/3", "4/3", "1/0", "junk", "1/", "/3", "-1/3", "1.5/3", ""] {
            match Shard::parse(spec, "--shard") {
                Err(Failure::Input(m)) => assert!(m.starts_with("--shard: ") && m.contains("K/N"), "{m}"),
                other => panic!("{spec}: {other:?}"),
            }
        }
        assert_eq!(Shard::parse(" 3/3 ", "--shard").unwrap(), Shard { index: 3, count: 3 });
    }

    #[test]
    fn job_array_variables_are_read_when_no_argument_is_given() {
        let slurm = [("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "4")];
        assert_eq!(Shard::resolve(None, env(&slurm)).unwrap().unwrap().0, Shard { index: 1, count: 4 });
        let slurm1 = [("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "1")];
        assert_eq!(Shard::resolve(None, env(&slurm1)).unwrap().unwrap().0, Shard { index: 4, count: 4 });
        let other = [("DRAPE_SHARD_INDEX", "2"), ("DRAPE_SHARD_COUNT", "3")];
        assert_eq!(Shard::resolve(None, env(&other)).unwrap().unwrap().0, Shard { index: 2, count: 3 });
        assert_eq!(Shard::resolve(Some("1/2"), env(&other)).unwrap().unwrap().0, Shard { index: 1, count: 2 });
        assert!(Shard::resolve(None, env(&[])).unwrap().is_none());
        assert!(matches!(
            Shard::resolve(None, env(&[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "4")])),
            Err(Failure::Input(_))
        ));
        assert!(matches!(
            Shard::resolve(None, env(&[("DRAPE_SHARD_INDEX", "5"), ("DRAPE_SHARD_COUNT", "4")])),
            Err(Failure::Input(_))
        ));
    }
}
