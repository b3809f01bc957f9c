//! [`largest_component`]: the biggest 8-connected blob of a 0/1 mask, with its area and
//! centroid, by union-find over the mask's horizontal runs (one pass, no label image).

/// One connected component.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Component {
    /// Pixel count.
    pub area_px: u64,
    /// Sum of the pixel centres' x (x + 0.5).
    sum_x: f64,
    /// Sum of the pixel centres' y.
    sum_y: f64,
}

impl Component {
    /// Centroid u (pixel (x, y) covers [x, x+1) × [y, y+1), so its centre is x + 0.5).
    pub fn u_px(&self) -> f64 {
        self.sum_x / self.area_px as f64
    }

    /// Centroid v.
    pub fn v_px(&self) -> f64 {
        self.sum_y / self.area_px as f64
    }
}

/// Scratch buffers of the labelling, reused between frames.
#[derive(Debug, Default, Clone)]
pub struct Components {
    /// Runs of the previous and current row: (x_start, x_end exclusive, label).
    prev: Vec<(usize, usize, usize)>,
    cur: Vec<(usize, usize, usize)>,
    parent: Vec<usize>,
    stats: Vec<Component>,
    /// Per run: whether it has a pixel set in the `keep` mask.
    kept: Vec<bool>,
}

impl Components {
    fn find(&mut self, mut a: usize) -> usize {
        while self.parent[a] != a {
            self.parent[a] = self.parent[self.parent[a]];
            a = self.parent[a];
        }
        a
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi] = lo;
        }
    }
}

/// The largest 8-connected component of the nonzero pixels of `mask` (`width` per row);
/// with `keep`, only components with at least one pixel set in `keep` count (opening by
/// reconstruction when `keep` is the mask's erosion).
pub fn largest_component(
    mask: &[u8],
    width: usize,
    keep: Option<&[u8]>,
    cc: &mut Components,
) -> Option<Component> {
    cc.prev.clear();
    cc.parent.clear();
    cc.stats.clear();
    cc.kept.clear();
    for (y, row) in mask.chunks_exact(width).enumerate() {
        cc.cur.clear();
        let mut x = 0;
        while x < width {
            if row[x] == 0 {
                x += 1;
                continue;
            }
            let start = x;
            while x < width && row[x] != 0 {
                x += 1;
            }
            let label = cc.parent.len();
            cc.parent.push(label);
            let n = (x - start) as f64;
            // Σ (x + 0.5) over the run = n·(start + end)/2.
            cc.stats.push(Component {
                area_px: (x - start) as u64,
                sum_x: n * (start + x) as f64 / 2.0,
                sum_y: n * (y as f64 + 0.5),
            });
            let row_start = y * width;
            cc.kept.push(keep.is_none_or(|k| {
                k.get(row_start + start..row_start + x)
                    .is_some_and(|run| run.iter().any(|&v| v != 0))
            }));
            cc.cur.push((start, x, label));
        }
        // 8-connectivity: a run touches a previous-row run that overlaps it widened by one.
        let (mut i, mut j) = (0, 0);
        while i < cc.cur.len() && j < cc.prev.len() {
            let (s, e, l) = cc.cur[i];
            let (ps, pe, pl) = cc.prev[j];
            if ps <= e && s <= pe {
                cc.union(l, pl);
            }
            if pe < e {
                j += 1;
            } else {
                i += 1;
            }
        }
        std::mem::swap(&mut cc.prev, &mut cc.cur);
    }
    // Fold every run into its root.
    for l in 0..cc.parent.len() {
        let r = cc.find(l);
        if r != l {
            let s = cc.stats[l];
            let root = &mut cc.stats[r];
            root.area_px += s.area_px;
            root.sum_x += s.sum_x;
            root.sum_y += s.sum_y;
            cc.kept[r] |= cc.kept[l];
        }
    }
    (0..cc.parent.len())
        .filter(|&l| cc.parent[l] == l && cc.kept[l])
        .map(|l| cc.stats[l])
        .max_by_key(|c| c.area_px)
}
