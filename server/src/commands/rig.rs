//! `relit rig`: rig files from other sources. `relit rig from-gltf SCENE --out rig.json` turns
//! the glTF file's KHR_lights_punctual lights into a rig (docs/gltf-lights.md).
use std::path::{Path, PathBuf};

use clap::{Args as ClapArgs, Subcommand};
use relit_compute::light::rig::rig_to_json;
use relit_engine::Scene;

use crate::exit::{CliError, CliResult};

#[derive(ClapArgs)]
pub struct Args {
    #[command(subcommand)]
    pub command: RigCommand,
}

#[derive(Subcommand)]
pub enum RigCommand {
    /// Write the glTF file's lights (KHR_lights_punctual) as a rig.
    FromGltf {
        /// The .gltf or .glb file.
        scene: String,
        /// Where to write the rig (JSON).
        #[arg(long)]
        out: PathBuf,
    },
}

pub fn run(args: Args) -> CliResult {
    match args.command {
        RigCommand::FromGltf { scene, out } => {
            let scene = Scene::load(&scene)?;
            let count = write_rig_of(&scene, &out)?;
            println!("wrote {} ({count} lights)", out.display());
            Ok(())
        }
    }
}

/// Writes `scene`'s lights as a rig to `out` (atomically: a temporary file, then rename), with
/// a warning on stderr for each thing the conversion drops; returns how many lights. A scene
/// without lights is an error naming the file: an empty rig is not what was asked for.
pub fn write_rig_of(scene: &Scene, out: &Path) -> CliResult<usize> {
    let lights = scene.lights()?;
    if lights.is_empty() {
        return Err(CliError::input("the scene has no lights (glTF KHR_lights_punctual) to make a rig of"));
    }
    let converted = relit_server::gltf_lights::rig_from_scene_lights(&lights);
    for note in &converted.notes {
        eprintln!("relit: warning: {note}");
    }
    let text = rig_to_json(&converted.rig);
    let tmp = out.with_extension("json.tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, out))
        .map_err(|e| CliError::input(format!("{}: cannot write the rig ({e})", out.display())))?;
    Ok(converted.rig.lights.len())
}
