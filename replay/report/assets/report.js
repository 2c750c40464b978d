(function () {
  "use strict";
  var payloads = new Map();
  function specs(id) {
    if (!payloads.has(id)) {
      var text = document.getElementById(id).textContent.trim();
      var bytes = Uint8Array.from(atob(text), function (c) { return c.charCodeAt(0); });
      var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
      payloads.set(id, new Response(stream).text().then(JSON.parse).then(function (all) {
        Object.keys(all).forEach(function (key) { all[key].data.forEach(unpack); });
        return all;
      }));
    }
    return payloads.get(id);
  }
  function numbers(packed) {  // report_html.unpack_numbers
    var scale = Math.pow(10, packed.e), acc = 0;
    return packed.d.map(function (d) { if (d === null) { return null; } acc += d; return acc / scale; });
  }
  function unpack(trace) {
    ["x", "y"].forEach(function (k) {
      var v = trace[k];
      if (v && !Array.isArray(v) && typeof v === "object" && "d" in v) { trace[k] = numbers(v); }
    });
  }
  var config = {displaylogo: false, responsive: true};
  var drawn = new Map();
  function draw(el) {
    if (!drawn.has(el)) {
      drawn.set(el, specs(el.dataset.payload).then(function (all) {
        var spec = all[el.dataset.key];
        el.textContent = "";
        return Plotly.newPlot(el, spec.data, spec.layout, config);
      }).then(function () { el.dataset.rendered = "1"; }, function (err) {
        el.dataset.rendered = "error";
        console.error("figure " + el.id + " could not be drawn: " + err);
      }));
    }
    return drawn.get(el);
  }
  var plots = Array.prototype.slice.call(document.querySelectorAll(".plot[data-payload]"));
  var inView = plots.filter(function (el) { return el.getBoundingClientRect().top < window.innerHeight; });
  var observer = new IntersectionObserver(function (entries) {
    entries.forEach(function (e) { if (e.isIntersecting) { observer.unobserve(e.target); draw(e.target); } });
  }, {rootMargin: "800px 0px"});
  plots.forEach(function (el) { observer.observe(el); });
  window.demoreel = {
    plots: plots,
    drawAll: function () { return Promise.all(plots.map(draw)).then(function () { return performance.now(); }); },
    firstScreen: Promise.all(inView.map(draw)).then(function () { return performance.now(); })
  };
  function sortBy(th) {
    var table = th.closest("table"), body = table.tBodies[0], col = +th.dataset.col;
    var dir = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
    var sign = dir === "ascending" ? 1 : -1, numeric = th.dataset.type === "num";
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = a.cells[col].dataset.v, y = b.cells[col].dataset.v;
      if (x === "" || y === "") { return (x === "") - (y === ""); }
      var c = numeric ? parseFloat(x) - parseFloat(y) : x.localeCompare(y);
      return sign * c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
    table.querySelectorAll("th").forEach(function (h) { h.setAttribute("aria-sort", "none"); });
    th.setAttribute("aria-sort", dir);
  }
  document.querySelectorAll("table.sortable th[data-col]").forEach(function (th) {
    th.addEventListener("click", function () { sortBy(th); });
  });
})();
