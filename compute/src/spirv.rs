//! Embedded SPIR-V modules and the few checks the runtime makes on them before use.

use crate::error::{Error, Result};

/// First word of every SPIR-V module (SPIR-V specification 1.6, section 3.1).
const MAGIC: u32 = 0x0723_0203;
/// `OpExecutionMode` (SPIR-V specification, section 3.52.6).
const OP_EXECUTION_MODE: u32 = 16;
/// Execution mode `LocalSize` (section 3.6): literal x, y, z follow.
const EXECUTION_MODE_LOCAL_SIZE: u32 = 17;
/// Words in the module header before the first instruction (section 2.3).
const HEADER_WORDS: usize = 5;

/// A compiled kernel embedded in the binary by `build.rs` (see [`crate::kernels`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spirv {
    /// Path of the GLSL source below `compute/kernels`, without extension (`display`,
    /// `tests/spec_scale`). Names pipelines in errors and in the pipeline cache.
    pub name: &'static str,
    /// The module as glslang wrote it: little-endian 32-bit words.
    pub bytes: &'static [u8],
}

impl Spirv {
    /// A module made at run time (a light shader compiled by glslang), under `name`. The
    /// kernel interface holds `'static` modules, so each distinct (name, words) is kept for the
    /// rest of the process, once however often it is made again: as the pipelines made from it
    /// are kept by the context's cache. Refused, naming `name`, when the words are not SPIR-V.
    pub fn runtime(name: &str, words: &[u32]) -> Result<Spirv> {
        use std::collections::HashMap;
        use std::sync::{Mutex, OnceLock};
        type Modules = Mutex<HashMap<(String, Vec<u32>), Spirv>>;
        static MODULES: OnceLock<Modules> = OnceLock::new();
        let modules = MODULES.get_or_init(Default::default);
        let mut modules = modules.lock().unwrap_or_else(|e| e.into_inner());
        let key = (name.to_string(), words.to_vec());
        if let Some(s) = modules.get(&key) {
            return Ok(*s);
        }
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        let spirv = Spirv { name: Box::leak(name.to_string().into_boxed_str()), bytes: Box::leak(bytes.into_boxed_slice()) };
        spirv.words()?;
        spirv.local_size()?;
        modules.insert(key, spirv);
        Ok(spirv)
    }

    /// The module as 32-bit words, after checking its length and magic number (build.rs checked
    /// them too; this guards hand-made `Spirv` values). `include_bytes!` data is only byte
    /// aligned, so the words are copied rather than cast.
    pub fn words(&self) -> Result<Vec<u32>> {
        let invalid = |reason| Error::InvalidSpirv { kernel: self.name, reason };
        if self.bytes.len() < HEADER_WORDS * 4 || !self.bytes.len().is_multiple_of(4) {
            return Err(invalid("length is not a whole number of 32-bit words past the header"));
        }
        let words: Vec<u32> = self.bytes.chunks_exact(4).map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]])).collect();
        if words[0] != MAGIC {
            return Err(invalid("missing the SPIR-V magic number (not little-endian SPIR-V?)"));
        }
        Ok(words)
    }

    /// The workgroup size from the module's `LocalSize` execution mode, so the dispatch grid is
    /// computed from what the shader declares rather than from a second copy of the number.
    pub fn local_size(&self) -> Result<[u32; 3]> {
        let invalid = |reason| Error::InvalidSpirv { kernel: self.name, reason };
        let words = self.words()?;
        let mut i = HEADER_WORDS;
        while i < words.len() {
            // Each instruction's first word: word count in the high half, opcode in the low.
            let count = (words[i] >> 16) as usize;
            let opcode = words[i] & 0xffff;
            if count == 0 || i + count > words.len() {
                return Err(invalid("truncated instruction stream"));
            }
            // OpExecutionMode <entry point> LocalSize x y z
            if opcode == OP_EXECUTION_MODE && count == 6 && words[i + 2] == EXECUTION_MODE_LOCAL_SIZE {
                return Ok([words[i + 3], words[i + 4], words[i + 5]]);
            }
            i += count;
        }
        Err(invalid("no LocalSize execution mode (local_size_x_id is not supported)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_kernel_declares_8x8_workgroups() {
        assert_eq!(crate::kernels::DISPLAY.local_size().unwrap(), [8, 8, 1]);
    }

    #[test]
    fn every_embedded_kernel_is_valid_spirv() {
        for k in crate::kernels::ALL.iter().chain(crate::kernels::tests::ALL) {
            let words = k.words().unwrap();
            assert_eq!(words[0], MAGIC, "{}", k.name);
            k.local_size().unwrap();
        }
    }

    #[test]
    fn runtime_modules_are_kept_once_and_checked() {
        let words = crate::kernels::DISPLAY.words().unwrap();
        let a = Spirv::runtime("display (run time)", &words).unwrap();
        let b = Spirv::runtime("display (run time)", &words).unwrap();
        assert!(std::ptr::eq(a.bytes, b.bytes), "the same module is kept once");
        assert_eq!(a.bytes, crate::kernels::DISPLAY.bytes);
        assert_eq!(a.local_size().unwrap(), [8, 8, 1]);
        assert!(matches!(Spirv::runtime("junk", &[1, 2, 3, 4, 5, 6]), Err(Error::InvalidSpirv { kernel: "junk", .. })));
    }

    #[test]
    fn rejects_bad_length_and_magic() {
        static SHORT: [u8; 6] = [3, 2, 35, 7, 0, 0];
        static NOT_SPIRV: [u8; 20] = [0; 20];
        for bytes in [&SHORT[..], &NOT_SPIRV[..]] {
            let spirv = Spirv { name: "bad", bytes };
            assert!(matches!(spirv.words(), Err(Error::InvalidSpirv { kernel: "bad", .. })));
        }
    }
}
