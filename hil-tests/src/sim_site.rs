//! The simulated site the session tests run on: the demo's default site and its devices
//! connected through the real paths (the GeoCOM driver on the virtual station's pty, the UR
//! client on the simulated controller's TCP ports).

use std::sync::Arc;

use tsloc_experiment::{DemoSettings, Devices, start};
use tsloc_sim::site::{ExperimentSite, SiteParams};

/// The default simulated site.
pub fn site() -> Arc<ExperimentSite> {
    Arc::new(ExperimentSite::generate(SiteParams::default()))
}

/// Fresh devices on `site` (a restarted process gets new ones).
pub fn devices(site: &Arc<ExperimentSite>) -> Devices {
    start(&site.params, &DemoSettings::default()).expect("simulated site")
}
