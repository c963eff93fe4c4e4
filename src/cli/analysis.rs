//! The flags of the dictionary analyses, shared by `aec figures` and `aec study report`: the
//! Gabor fits and the rearing measures.

use aec::analysis::{
    BINOCULARITY_EDGES, GaborFitParams, GaborFitValidParams, RearingParams, RearingValidParams,
};

/// The options of the Gabor fits.
#[derive(clap::Args, Debug, Clone)]
pub struct GaborFitArgs {
    /// Levenberg-Marquardt starts per Gabor fit (more: slower, slightly lower residuals).
    #[arg(long, default_value_t = 4)]
    fit_starts: usize,
    /// Skip the joint fits of pairs of sub-fields (the lab's reading of section 3.1; they
    /// take about four times the independent fits' time).
    #[arg(long)]
    no_joint_fits: bool,
}

impl GaborFitArgs {
    /// The checked options.
    pub fn check(&self) -> anyhow::Result<GaborFitValidParams> {
        Ok(GaborFitParams {
            starts: self.fit_starts,
            joint: !self.no_joint_fits,
            ..Default::default()
        }
        .check()?)
    }
}

/// The options of the rearing measures (Klimmasch et al. 2021: binocularity, the left eye's
/// orientations).
#[derive(clap::Args, Debug, Clone)]
pub struct RearingArgs {
    /// Bin edges of the binocularity histograms, comma-separated, strictly increasing from -1
    /// to 1.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_values_t = BINOCULARITY_EDGES
    )]
    binocularity_edges: Vec<f64>,
    /// The largest share of a frame's energy a Gabor fit may leave unexplained for the
    /// binocularity index (eq. 11) and the left eye's orientation histogram to count it.
    #[arg(long, default_value_t = 0.2)]
    max_unexplained: f64,
}

impl RearingArgs {
    /// The checked options.
    pub fn check(&self) -> anyhow::Result<RearingValidParams> {
        Ok(RearingParams {
            binocularity_edges: self.binocularity_edges.clone(),
            max_unexplained: self.max_unexplained,
        }
        .check()?)
    }
}
