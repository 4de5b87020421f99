//! `emulate`: the hob emulator on Zenoh, or a whole emulated session written to MCAP.

use std::path::PathBuf;

use anyhow::Result;

use hobtwin::live::emulator::{self, EmulatorConfig};
use hobtwin::live::session::{close, shutdown_signal};

use crate::live::{hob, ZenohArgs};

#[derive(clap::Args)]
pub struct EmulateArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Hob id.
    #[arg(long, default_value = "hob1")]
    hob: String,
    /// Frying-sensor level F2 or F5, or a pan objective temperature in °C.
    #[arg(long, default_value = "F2")]
    level: String,
    /// The hob and product to emulate.
    #[arg(long, default_value = "twin-config/burger-f2.toml")]
    scene: PathBuf,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Thermocouple noise, standard deviation (K).
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Seed of the noise (the default depends on the hob id).
    #[arg(long)]
    seed: Option<u64>,
    /// Turn the product over at these times since placement (s), e.g. `300` or `60,120,180`.
    #[arg(long, value_delimiter = ',')]
    flip_at: Vec<f64>,
    /// After removing the product, keep the hob on and publishing this long (s), so that a twin
    /// follows the product's rest.
    #[arg(long, default_value_t = 0.0)]
    rest: f64,
    /// Cook a product drawn with this seed from the scene's `[estimation.prior]` (its initial
    /// temperature, height, contact, water and pan losses) while the twin is told the nominal
    /// scene; what it is and its temperatures go to `truth/{id}/…`, which no twin reads.
    #[arg(long, value_name = "SEED")]
    vary: Option<u64>,
    /// Also publish a food probe at the core, `hob/{id}/probe/temperature` with its depth below
    /// the top, while the product is on the pan.
    #[arg(long)]
    probe: bool,
    /// Also publish a top-surface infrared thermometer, `hob/{id}/top/temperature` (the top
    /// face's mean temperature), while the product is on the pan.
    #[arg(long)]
    top_ir: bool,
    /// Write the whole session to this MCAP file as fast as it computes, instead of publishing
    /// it live (the same arguments give the same file, byte for byte).
    #[arg(long)]
    to_mcap: Option<PathBuf>,
}

pub async fn emulate(args: EmulateArgs) -> Result<()> {
    let defaults = hob(&args.scene, &args.hob, &args.level)?;
    let config = EmulatorConfig {
        prefix: args.zenoh.prefix.clone(),
        speed: args.speed,
        noise_k: args.noise,
        seed: args.seed.unwrap_or(defaults.seed),
        flip_at_s: args.flip_at.clone(),
        rest_s: args.rest,
        vary: args.vary,
        probe: args.probe,
        top_ir: args.top_ir,
        ..defaults
    };
    if let Some(path) = &args.to_mcap {
        let (report, written) = hobtwin::sessions::emulated::write_session(&config, path, &args.level)?;
        eprintln!(
            "wrote {}: {} messages ({} samples), {} bytes",
            path.display(),
            written.messages,
            report.samples.len(),
            written.bytes
        );
        return Ok(());
    }
    let session = args.zenoh.options().open().await?;
    eprintln!("emulating hob '{}' at {} ({}×)", args.hob, args.level, args.speed);
    let report = emulator::run(&session, config, Box::pin(shutdown_signal())).await;
    close(&session).await?;
    eprintln!("done: {} samples published", report?.samples.len());
    Ok(())
}
