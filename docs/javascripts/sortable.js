// Sort a table inside <div class="sortable"> by the column whose head is clicked (again: the other way).
// Numbers sort as numbers; a link's text is its cell's. Ours, a few lines: no script is fetched at run time.
document.addEventListener("DOMContentLoaded", () => {
  for (const table of document.querySelectorAll("div.sortable table")) {
    table.querySelectorAll("th").forEach((head, column) => {
      head.style.cursor = "pointer";
      head.title = "sort by this column";
      head.addEventListener("click", () => {
        const body = table.tBodies[0];
        const down = head.dataset.order !== "down";
        head.dataset.order = down ? "down" : "up";
        const value = (row) => row.cells[column].textContent.replace("‡", "").trim();
        const rows = Array.from(body.rows).sort((a, b) => {
          const x = value(a), y = value(b);
          const nx = parseFloat(x), ny = parseFloat(y);
          const order = isNaN(nx) || isNaN(ny) ? x.localeCompare(y) : nx - ny;
          return down ? -order : order;
        });
        rows.forEach((row) => body.appendChild(row));
      });
    });
  }
});
