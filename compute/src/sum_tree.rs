//! The shape of the scheduler's partial-sum tree (docs/architecture.md, "The scheduler").
//!
//! The lights of a rig, in rig order, are the leaves. Each light has a rank from a hash of its
//! name (the number of trailing zero base-[`FANOUT`] digits: rank >= k with probability
//! FANOUT^-k). Level k groups the items of level k-1 into runs that end after each item of rank
//! k or more (a node's rank is its last item's), until one run is left: the top, whose items are
//! summed with the emission into the frame. This is a Merkle search tree's shape: a function of
//! the names in order alone (so a batch render of a rig builds the same tree, and sums in the same
//! order, as a session that reached that rig through any sequence of edits), about FANOUT
//! children a node and log_FANOUT(N) levels, and adding, removing or renaming one light changes
//! the runs along its own path only (O(log N) nodes), where a tree cut by position would shift
//! every node after it.
//!
//! A single-item run is not a node: its item goes up a level as it is.

/// Expected children of a node. 4 minimises the buffers a grab and a settle read
/// (about (FANOUT - 1) and FANOUT a level, over log_FANOUT(N) levels) within a few reduce
/// dispatches a level.
pub const FANOUT_BITS: u32 = 2;
pub const FANOUT: u32 = 1 << FANOUT_BITS;

/// An item of a node: a light (its index in the rig) or another node (its index in
/// [`Shape::nodes`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Item {
    Light(usize),
    Node(usize),
}

/// The tree: nodes children-first (every node's items come before it), and the top's items.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shape {
    pub nodes: Vec<Vec<Item>>,
    pub top: Vec<Item>,
    /// Per node, its first and last light (the span of rig order it sums).
    pub spans: Vec<(usize, usize)>,
}

/// A light's rank from its name: the trailing zero base-FANOUT digits of [`name_hash`].
pub fn rank(name: &str) -> u32 {
    match name_hash(name) {
        0 => 64 / FANOUT_BITS,
        h => h.trailing_zeros() / FANOUT_BITS,
    }
}

/// FNV-1a (64 bit) of the name's UTF-8 bytes, finished with splitmix64's mixer. Written here,
/// not taken from a library, because it defines the canonical summation order and with it the
/// bits of every settled frame: it must never change with a dependency's version.
pub fn name_hash(name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^= h >> 30;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

impl Shape {
    /// The tree over lights of these ranks (in rig order).
    pub fn build(ranks: &[u32]) -> Shape {
        let mut shape = Shape::default();
        // The current level's items with their ranks and spans.
        let mut level: Vec<(Item, u32, (usize, usize))> = ranks.iter().enumerate().map(|(i, &r)| (Item::Light(i), r, (i, i))).collect();
        let mut k = 1;
        loop {
            let closes = level.iter().filter(|(_, r, _)| *r >= k).count();
            // One run left (no item closes one before the last): it is the top.
            let last_closes = level.last().is_some_and(|(_, r, _)| *r >= k);
            if closes == 0 || (closes == 1 && last_closes) {
                shape.top = level.into_iter().map(|(item, _, _)| item).collect();
                return shape;
            }
            let mut next = Vec::new();
            let mut run: Vec<(Item, u32, (usize, usize))> = Vec::new();
            for entry in level {
                let ends = entry.1 >= k;
                run.push(entry);
                if ends {
                    next.push(shape.close(std::mem::take(&mut run)));
                }
            }
            if !run.is_empty() {
                next.push(shape.close(run));
            }
            level = next;
            k += 1;
        }
    }

    /// Makes a run a node (a single item goes up as it is).
    fn close(&mut self, mut run: Vec<(Item, u32, (usize, usize))>) -> (Item, u32, (usize, usize)) {
        if run.len() == 1 {
            return run.pop().unwrap();
        }
        let rank = run.last().unwrap().1;
        let span = (run[0].2 .0, run.last().unwrap().2 .1);
        self.nodes.push(run.into_iter().map(|(item, _, _)| item).collect());
        self.spans.push(span);
        (Item::Node(self.nodes.len() - 1), rank, span)
    }

    /// The tree of a rig with these light names.
    pub fn of_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Shape {
        Shape::build(&names.into_iter().map(rank).collect::<Vec<_>>())
    }

    /// Levels from the top down to the deepest light (a top of lights only: 1).
    pub fn depth(&self) -> usize {
        fn d(shape: &Shape, item: Item) -> usize {
            match item {
                Item::Light(_) => 0,
                Item::Node(j) => 1 + shape.nodes[j].iter().map(|&i| d(shape, i)).max().unwrap_or(0),
            }
        }
        1 + self.top.iter().map(|&i| d(self, i)).max().unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lights_in(shape: &Shape, item: Item, out: &mut Vec<usize>) {
        match item {
            Item::Light(i) => out.push(i),
            Item::Node(j) => shape.nodes[j].iter().for_each(|&c| lights_in(shape, c, out)),
        }
    }

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("light{i}")).collect()
    }

    #[test]
    fn every_light_once_in_rig_order_children_first() {
        for n in [0usize, 1, 2, 3, 10, 100, 1000] {
            let names = names(n);
            let s = Shape::of_names(names.iter().map(|s| s.as_str()));
            let mut seen = Vec::new();
            s.top.iter().for_each(|&c| lights_in(&s, c, &mut seen));
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "{n} lights");
            for (j, items) in s.nodes.iter().enumerate() {
                assert!(items.len() >= 2, "node {j} has {} items", items.len());
                assert!(items.iter().all(|c| !matches!(c, Item::Node(k) if *k >= j)), "node {j} comes after its children");
                let mut span = Vec::new();
                lights_in(&s, Item::Node(j), &mut span);
                assert_eq!((span[0], *span.last().unwrap()), s.spans[j]);
            }
        }
    }

    #[test]
    fn a_thousand_lights_make_a_shallow_tree_of_small_nodes() {
        let names = names(1000);
        let s = Shape::of_names(names.iter().map(|s| s.as_str()));
        // log4(1000) is about 5; the hash's luck gives a level or two either way.
        assert!((4..=8).contains(&s.depth()), "depth {}", s.depth());
        let widest = s.nodes.iter().map(|n| n.len()).chain([s.top.len()]).max().unwrap();
        assert!(widest <= 40, "a node of {widest} items");
        // About N / (FANOUT - 1) nodes.
        assert!((200..=500).contains(&s.nodes.len()), "{} nodes", s.nodes.len());
    }

    #[test]
    fn removing_a_light_changes_only_the_nodes_on_its_path() {
        let names = names(1000);
        let before = Shape::of_names(names.iter().map(|s| s.as_str()));
        let spans = |s: &Shape, names: &[String]| -> std::collections::HashSet<(String, String)> {
            s.spans.iter().map(|&(a, b)| (names[a].clone(), names[b].clone())).collect()
        };
        let old = spans(&before, &names);
        for removed in [0usize, 1, 500, 998, 999] {
            let mut less = names.clone();
            less.remove(removed);
            let after = Shape::of_names(less.iter().map(|s| s.as_str()));
            let new = spans(&after, &less);
            let changed = new.difference(&old).count();
            assert!(changed <= 2 * before.depth(), "removing light {removed} changed {changed} nodes");
        }
    }

    #[test]
    fn the_name_hash_is_fixed() {
        // The canonical summation order depends on it: a change changes settled frames' bits
        // (and every golden reference with them). Values computed independently (Python) when it was written.
        let h: Vec<String> = ["key", "fill", "", "light0"].iter().map(|n| format!("{:016x}", name_hash(n))).collect();
        assert_eq!(h, HASHES, "name_hash() changed");
        assert_eq!(rank("key"), name_hash("key").trailing_zeros() / FANOUT_BITS);
    }
    const HASHES: [&str; 4] = ["487eb6f7e0ea7e7c", "15c26c1e81d67dd9", "f52a15e9a9b5e89b", "e7b4f9c31267726f"];
}
