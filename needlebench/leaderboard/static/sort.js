document.querySelectorAll("table.sortable th").forEach((th, i) => {
  th.addEventListener("click", () => {
    const body = th.closest("table").tBodies[0], asc = th.dataset.dir !== "asc";
    th.closest("tr").querySelectorAll("th").forEach(h => delete h.dataset.dir);
    th.dataset.dir = asc ? "asc" : "desc";
    const key = td => td.dataset.sort !== undefined ? parseFloat(td.dataset.sort) : td.textContent;
    Array.from(body.rows).sort((a, b) => {
      const x = key(a.cells[i]), y = key(b.cells[i]);
      if (typeof x !== typeof y) return typeof x === "number" ? -1 : 1;  // text last
      const c = typeof x === "number" ? x - y || 0 : x.localeCompare(y);
      return asc ? c : -c;
    }).forEach(r => body.appendChild(r));
  });
});
