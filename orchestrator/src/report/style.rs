//! The look of every page: its stylesheet and the CSS classes that
//! colour a status or a verdict.

use crate::summary::{Status, Verdict};

/// The stylesheet of every page.
pub const CSS: &str = r#"
:root { color-scheme: light; }
body { margin: 0; background: #f4f5f7; color: #1d2330;
  font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
main { max-width: 1060px; margin: 0 auto; padding: 24px 28px 48px; background: #fff; }
h1 { font-size: 26px; margin: 0 0 4px; }
h2 { font-size: 20px; margin: 36px 0 10px; padding-bottom: 4px; border-bottom: 2px solid #e3e6ea; }
p.sub { margin: 0 0 16px; color: #5a6270; }
dl.facts { display: grid; grid-template-columns: repeat(auto-fill, minmax(230px, 1fr));
  gap: 6px 18px; margin: 0; }
dl.facts div { padding: 6px 10px; background: #f7f8fa; border-radius: 4px; }
dl.facts dt { font-size: 13px; color: #5a6270; }
dl.facts dd { margin: 0; font-variant-numeric: tabular-nums; overflow-wrap: anywhere; }
.banner { margin: 14px 0 0; padding: 10px 14px; border-left: 5px solid #c9302c;
  background: #fbeaea; }
.banner.ok { border-color: #2e8540; background: #eaf5ec; }
.banner.note { border-color: #d39e00; background: #fdf6e3; }
table { border-collapse: collapse; width: 100%; font-size: 14px; }
th, td { padding: 6px 8px; border-bottom: 1px solid #e3e6ea; text-align: left; vertical-align: top; }
th { background: #f0f2f5; font-weight: 600; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; }
td.num { white-space: nowrap; }
.spread { color: #5a6270; font-size: 12px; }
tbody tr:nth-child(even) td { background: #fafbfc; }
.scroll { overflow-x: auto; }
.scroll + .scroll { margin-top: 16px; }
.verdict { display: inline-block; padding: 1px 8px; border-radius: 10px; font-weight: 600;
  white-space: nowrap; }
.holds { background: #dff1e3; color: #1c5e2b; }
.mixed { background: #fdf0d5; color: #7a4f00; }
.does-not-hold { background: #f9dcdc; color: #8a1f1b; }
.status-ok { color: #1c5e2b; font-weight: 600; }
.status-bad { color: #8a1f1b; font-weight: 600; }
.status-warn { color: #7a4f00; font-weight: 600; }
.err { color: #5a6270; font-size: 13px; overflow-wrap: anywhere; }
.tuned { color: #7a4f00; }
td.name { white-space: nowrap; }
ul.notes { color: #5a6270; font-size: 14px; }
figure { margin: 22px 0; }
figure svg { display: block; width: 100%; height: auto; border: 1px solid #e3e6ea; }
figcaption { margin-top: 6px; color: #5a6270; font-size: 14px; }
figcaption code, p code { font-size: 13px; }
@media (max-width: 760px) {
  main { padding: 14px 10px 32px; }
  h1 { font-size: 22px; }
  table { font-size: 13px; }
  th, td { padding: 4px 5px; }
  .verdict { white-space: normal; }
  dl.facts { grid-template-columns: repeat(auto-fill, minmax(170px, 1fr)); }
  /* the claims stack: one block per claim, every cell named */
  table.stack thead { display: none; }
  table.stack, table.stack tbody, table.stack tr, table.stack td { display: block; }
  table.stack tr { border-bottom: 2px solid #d5d9df; padding: 4px 0; }
  table.stack td { border: none; padding: 2px 4px; }
  table.stack td::before { content: attr(data-label) ": "; color: #5a6270; font-size: 12px; }
  /* a figure keeps a width at which its text reads; it scrolls sideways */
  figure { overflow-x: auto; }
  figure svg { width: 720px; max-width: none; }
}
nav.back { margin: 0 0 8px; font-size: 14px; }
details { margin: 10px 0; }
details summary { cursor: pointer; color: #2a3a55; }
pre { background: #f7f8fa; border: 1px solid #e3e6ea; padding: 12px 14px; overflow-x: auto;
  font-size: 13px; line-height: 1.4; }
"#;

/// The CSS class of a status: green ok, amber for the `growing` warning,
/// red for the rest.
pub fn status_class(s: Status) -> &'static str {
    match s {
        Status::Ok => "status-ok",
        Status::Growing => "status-warn",
        Status::Diverged | Status::Failed | Status::Stopped => "status-bad",
    }
}

/// The CSS class of a claim's verdict.
pub fn verdict_class(v: Verdict) -> &'static str {
    match v {
        Verdict::Holds => "holds",
        Verdict::Mixed => "mixed",
        Verdict::DoesNotHold => "does-not-hold",
    }
}
