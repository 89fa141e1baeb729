//! The OpenAPI document, generated from the handlers' `#[utoipa::path]` attributes and the
//! DTOs' `ToSchema` derives, so it cannot drift from the code's types.

use super::{files, listing, routes};
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

/// Declares the bearer scheme that POST and DELETE name (needed when the server has a token).
struct BearerScheme;

impl Modify for BearerScheme {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        let components = doc.components.get_or_insert_with(Default::default);
        let scheme = HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build();
        components.add_security_scheme("bearer", SecurityScheme::Http(scheme));
    }
}

#[derive(OpenApi)]
#[openapi(
    modifiers(&BearerScheme),
    info(
        title = "collide",
        description = "SPH impact simulations for N-body collision records: batches of encounter \
            records in, jobs on a worker pool, results and statistics out. When the server has a \
            token file, POST and DELETE need `Authorization: Bearer <token>`."
    ),
    paths(
        routes::create_batch,
        routes::get_batch,
        routes::cancel_batch,
        routes::list_jobs,
        routes::get_job,
        routes::cancel_job,
        routes::get_result,
        listing::list_results,
        files::list_files,
        files::get_file,
        routes::evaluate,
        routes::statistics,
        routes::openapi,
        routes::healthz,
        routes::metrics,
    )
)]
pub struct ApiDoc;

/// The document as JSON text.
pub fn document() -> String {
    ApiDoc::openapi().to_json().expect("the OpenAPI document serialises")
}
