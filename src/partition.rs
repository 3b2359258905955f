//! Shards (`--partition`), with cargo-nextest's semantics: of the scenarios of a `check`, and of
//! the samples of a Monte Carlo study.

/// One shard (`check --partition`, `run --partition`), with cargo-nextest's semantics: `hash:K/N`
/// takes the jobs whose stable hash of their key (the scenario's path relative to the path it
/// was found under, `/`-separated, with ` < TRAJECTORY` for a trajectory job) is `K - 1`
/// modulo N, so a job's shard never changes when others are added or removed; `count:K/N`
/// takes every N-th job of the sorted list from the K-th. Either way the N shards are
/// disjoint and together run every job.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Partition {
    /// By hash (else by count).
    pub hash: bool,
    /// K, 1-based.
    pub shard: u64,
    /// N.
    pub total: u64,
}

impl std::str::FromStr for Partition {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let usage =
            "expected hash:K/N or count:K/N with 1 <= K <= N (as cargo-nextest's --partition)";
        let (kind, rest) = text
            .split_once(':')
            .ok_or_else(|| format!("`{text}`: {usage}"))?;
        let hash = match kind {
            "hash" => true,
            "count" => false,
            _ => return Err(format!("`{text}`: unknown kind `{kind}`; {usage}")),
        };
        let (k, n) = rest
            .split_once('/')
            .ok_or_else(|| format!("`{text}`: {usage}"))?;
        let number = |s: &str| {
            s.parse::<u64>()
                .map_err(|_| format!("`{text}`: `{s}` is not a whole number; {usage}"))
        };
        let (shard, total) = (number(k)?, number(n)?);
        if !(1..=total).contains(&shard) {
            return Err(format!("`{text}`: shard {shard} of {total}; {usage}"));
        }
        Ok(Self { hash, shard, total })
    }
}

impl Partition {
    /// Whether sample `index` of a Monte Carlo study is this shard's: by the stable hash of
    /// its decimal index, or every N-th from the K-th.
    pub fn has_sample(&self, index: usize) -> bool {
        let key = if self.hash {
            stable_hash(&index.to_string())
        } else {
            index as u64
        };
        key % self.total == self.shard - 1
    }

    /// Which of `keys` (in the batch's order) this shard runs.
    pub fn select(&self, keys: &[String]) -> Vec<bool> {
        if self.hash {
            keys.iter()
                .map(|k| stable_hash(k) % self.total == self.shard - 1)
                .collect()
        } else {
            let mut order: Vec<usize> = (0..keys.len()).collect();
            order.sort_by(|&a, &b| keys[a].cmp(&keys[b]));
            let mut chosen = vec![false; keys.len()];
            for (rank, &i) in order.iter().enumerate() {
                chosen[i] = rank as u64 % self.total == self.shard - 1;
            }
            chosen
        }
    }
}

/// FNV-1a (64 bit) of `text`'s bytes: fixed by its definition, so a shard's membership is the
/// same on every machine and with every build.
pub fn stable_hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl std::fmt::Display for Partition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = if self.hash { "hash" } else { "count" };
        write!(f, "{kind}:{}/{}", self.shard, self.total)
    }
}
