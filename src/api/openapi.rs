//! The OpenAPI document, generated from the handlers' `#[utoipa::path]` attributes and the
//! DTOs' `ToSchema` derives, so it cannot drift from the code's types.

use super::routes;
use utoipa::OpenApi;

#[derive(OpenApi)]
#[openapi(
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
