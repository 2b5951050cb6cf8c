//! A lighting cache in host memory as the compute side sees it: planar f32 channels (row 0 at
//! the top) plus object ids, one value per *slot*, a surface to shade. Slot i < width * height
//! is pixel i's front surface (a flat cache's one surface); a fragment cache's further fragments
//! follow in slots >= width * height, chained per pixel by [`CacheData::next`], front to back
//! (the engine's `Slots`, engine/include/relit/cache.hpp). A pixel's colour is the sum over its
//! slots of the slot's weight `a` times its shading. The server fills it from the engine's
//! OpenEXR reader; tests build their own.

#[derive(Debug, Clone, PartialEq)]
pub struct CacheData {
    pub width: u32,
    pub height: u32,
    /// World-space camera position (V points from the surface towards it).
    pub camera_position: [f32; 3],
    // Per slot from here on (`slots()` values each).
    pub p: [Vec<f32>; 3],
    pub n: [Vec<f32>; 3],
    pub kd: [Vec<f32>; 3],
    pub ks: [Vec<f32>; 3],
    pub kr: [Vec<f32>; 3],
    pub ke: [Vec<f32>; 3],
    pub rough: Vec<f32>,
    pub ao: Vec<f32>,
    /// The slot's weight in its pixel: coverage (times the transmittance of the fragments in
    /// front); 0 where no surface.
    pub a: Vec<f32>,
    pub z: Vec<f32>,
    pub ids: Vec<u32>,
    /// Per slot, the next slot of the same pixel (0: none; a next slot is >= width * height and
    /// greater than the slot linking to it). Empty when every pixel has one slot.
    pub next: Vec<u32>,
    /// The objects' names, object id i + 1 at index i (the cache's relit.objects; empty when it
    /// names none): what linking by name matches ([`crate::light::Light::resolved_linking`]).
    pub object_names: Vec<String>,
}

impl CacheData {
    /// A cache of `width` x `height` empty pixels (A = 0, ao = 1, rough = 1, all else 0).
    pub fn blank(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        let z = || vec![0.0f32; n];
        let z3 = || [vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]];
        CacheData {
            width,
            height,
            camera_position: [0.0; 3],
            p: z3(),
            n: z3(),
            kd: z3(),
            ks: z3(),
            kr: z3(),
            ke: z3(),
            rough: vec![1.0; n],
            ao: vec![1.0; n],
            a: z(),
            z: z(),
            ids: vec![0; n],
            next: Vec::new(),
            object_names: Vec::new(),
        }
    }

    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Surfaces to shade: `pixels()` front slots plus a fragment cache's further fragments.
    pub fn slots(&self) -> usize {
        self.ids.len()
    }

    /// Whether some pixel has more than one slot.
    pub fn has_fragments(&self) -> bool {
        !self.next.is_empty()
    }

    /// The slots of pixel `i`, front to back.
    pub fn slots_of(&self, i: usize) -> SlotIter<'_> {
        SlotIter { next: &self.next, slot: Some(i) }
    }

    /// Per pixel, its coverage: the f32 sum of its slots' weights, front to back (the display's
    /// alpha; what the kernels add up in the same order).
    pub fn coverage(&self) -> Vec<f32> {
        (0..self.pixels()).map(|i| self.pixel_sum(i, |s| self.a[s])).collect()
    }

    /// Per pixel, its emission premultiplied like the lights: the sum over its slots of
    /// Ke * weight, front to back (a flat cache: Ke * A).
    pub fn emission(&self) -> [Vec<f32>; 3] {
        std::array::from_fn(|c| (0..self.pixels()).map(|i| self.pixel_sum(i, |s| self.ke[c][s] * self.a[s])).collect())
    }

    /// `f` summed over pixel `i`'s slots in f32, front to back, starting from the front slot's
    /// value itself (not 0 + it), as the kernels do.
    fn pixel_sum(&self, i: usize, f: impl Fn(usize) -> f32) -> f32 {
        let mut slots = self.slots_of(i);
        let first = slots.next().map_or(0.0, &f);
        slots.fold(first, |sum, s| sum + f(s))
    }

    /// Pixel `i` alone, as a 1x1 cache with all of its slots (shading one pixel on the CPU:
    /// picking).
    pub fn pixel(&self, i: usize) -> CacheData {
        let slots: Vec<usize> = self.slots_of(i).collect();
        let one = |v: &Vec<f32>| slots.iter().map(|&s| v[s]).collect::<Vec<f32>>();
        let three = |v: &[Vec<f32>; 3]| [one(&v[0]), one(&v[1]), one(&v[2])];
        let next = if slots.len() > 1 {
            (0..slots.len() as u32).map(|k| if (k as usize) + 1 < slots.len() { k + 1 } else { 0 }).collect()
        } else {
            Vec::new()
        };
        CacheData {
            width: 1,
            height: 1,
            camera_position: self.camera_position,
            p: three(&self.p),
            n: three(&self.n),
            kd: three(&self.kd),
            ks: three(&self.ks),
            kr: three(&self.kr),
            ke: three(&self.ke),
            rough: one(&self.rough),
            ao: one(&self.ao),
            a: one(&self.a),
            z: one(&self.z),
            ids: slots.iter().map(|&s| self.ids[s]).collect(),
            next,
            object_names: self.object_names.clone(),
        }
    }

    /// Checks every plane has a value per slot, at least one slot per pixel, and that the slot
    /// chains are well formed (each link forward to a slot >= pixels, no slot in two chains);
    /// `Err` names the first problem.
    pub fn check(&self) -> Result<(), String> {
        let pixels = self.pixels();
        let n = self.ids.len();
        if n < pixels {
            return Err(format!("cache has {n} slots (ids) for {pixels} pixels"));
        }
        if u32::try_from(n).is_err() {
            return Err(format!("cache has {n} slots, over the 2^32 slot indices hold"));
        }
        let planes: [(&str, usize); 21] = [
            ("P.X", self.p[0].len()),
            ("P.Y", self.p[1].len()),
            ("P.Z", self.p[2].len()),
            ("N.X", self.n[0].len()),
            ("N.Y", self.n[1].len()),
            ("N.Z", self.n[2].len()),
            ("Kd.R", self.kd[0].len()),
            ("Kd.G", self.kd[1].len()),
            ("Kd.B", self.kd[2].len()),
            ("Ks.R", self.ks[0].len()),
            ("Ks.G", self.ks[1].len()),
            ("Ks.B", self.ks[2].len()),
            ("Kr.R", self.kr[0].len()),
            ("Kr.G", self.kr[1].len()),
            ("Kr.B", self.kr[2].len()),
            ("Ke.R", self.ke[0].len()),
            ("Ke.G", self.ke[1].len()),
            ("Ke.B", self.ke[2].len()),
            ("rough", self.rough.len()),
            ("ao", self.ao.len()),
            ("A", self.a.len()),
        ];
        for (name, len) in planes {
            if len != n {
                return Err(format!("cache channel {name} has {len} values for {n} slots"));
            }
        }
        if self.z.len() != n {
            return Err(format!("cache channel Z has {} values for {n} slots", self.z.len()));
        }
        if self.next.is_empty() {
            return if n == pixels { Ok(()) } else { Err(format!("cache has {n} slots for {pixels} pixels and no slot links")) };
        }
        if self.next.len() != n {
            return Err(format!("cache slot links have {} values for {n} slots", self.next.len()));
        }
        let mut linked = vec![false; n - pixels];
        for (s, &to) in self.next.iter().enumerate() {
            let to = to as usize;
            if to == 0 {
                continue;
            }
            if to < pixels || to <= s || to >= n {
                return Err(format!("cache slot {s} links to slot {to}: a next slot lies in {}..{n}, after its own", pixels.max(s + 1)));
            }
            if std::mem::replace(&mut linked[to - pixels], true) {
                return Err(format!("cache slot {to} is linked to twice"));
            }
        }
        if let Some(k) = linked.iter().position(|l| !l) {
            return Err(format!("cache slot {} belongs to no pixel (nothing links to it)", pixels + k));
        }
        Ok(())
    }
}

/// The slots of one pixel, front to back ([`CacheData::slots_of`]).
pub struct SlotIter<'a> {
    next: &'a [u32],
    slot: Option<usize>,
}

impl Iterator for SlotIter<'_> {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        let s = self.slot?;
        self.slot = self.next.get(s).copied().filter(|&t| t != 0).map(|t| t as usize);
        Some(s)
    }
}
