// Unit tests of the compare view's URL state and its split into Fig. 2 / Fig. 3 panels.

import { describe, expect, it } from "vitest";
import { methodColour, panels, panelYardsticks, parseSelection, selectionQuery, yardstickBase } from "./compareSel";

describe("compare selection", () => {
  it("reads and writes the URL, dropping malformed values", () => {
    const s = parseSelection("?batch=3&method=ours,no_edm,bad%20x&scenario=v4&runs=1,x,0,7");
    expect(s).toEqual({ batch: "3", methods: ["ours", "no_edm"], scenarios: ["v4"], runs: [1, 7] });
    expect(parseSelection(`?${selectionQuery(s)}`)).toEqual(s);
    expect(parseSelection("?batch=0").batch).toBe("");
  });

  it("splits methods into Fig. 2 and Fig. 3 panels per scale, scales in numeric order", () => {
    const p = panels([
      { method: "no_ta", scenario: "v12" },
      { method: "ours", scenario: "v12" },
      { method: "smarl", scenario: "v12" },
      { method: "ours", scenario: "v4" },
    ]);
    expect(p).toEqual([
      { scenario: "v4", figure: 2, methods: ["ours"] },
      { scenario: "v12", figure: 2, methods: ["ours", "smarl"] },
      { scenario: "v12", figure: 3, methods: ["ours", "no_ta"] },
    ]);
    // Only ours and ablations: one Fig. 3 panel.
    expect(panels([{ method: "ours", scenario: "v8" }, { method: "no_edm", scenario: "v8" }])).toEqual([{ scenario: "v8", figure: 3, methods: ["ours", "no_edm"] }]);
    // A baseline beside ablations, without ours, still gets its Fig. 2.
    expect(panels([{ method: "smarl", scenario: "v8" }, { method: "no_edm", scenario: "v8" }])).toEqual([
      { scenario: "v8", figure: 2, methods: ["smarl"] },
      { scenario: "v8", figure: 3, methods: ["no_edm"] },
    ]);
  });

  it("colours methods as the report's figures do", () => {
    expect(methodColour("ours")).toBe("rgb(214,39,40)");
    expect(methodColour("custom")).toBe(methodColour("custom"));
  });

  it("draws the yardsticks of the game without EDM only beside a method that plays it", () => {
    const ys = ["random", "chase", "rule", "chase_sync", "rule_sync"].map((name) => ({ name, scenario: "v8" }));
    const timing: Record<string, string> = { ours: "event", smarl: "primitive", no_edm: "sync" };
    const names = (methods: string[]) => panelYardsticks(ys, methods, (m) => timing[m]).map((y) => y.name);
    expect(names(["ours", "smarl"])).toEqual(["random", "chase", "rule"]);
    expect(names(["ours", "no_edm"])).toEqual(["random", "chase", "rule", "chase_sync", "rule_sync"]);
    expect(names(["mine"])).toEqual(["random", "chase", "rule"]);
    expect(["chase_sync", "bound_sync", "rule", "bound"].map(yardstickBase)).toEqual(["chase", "bound", "rule", "bound"]);
  });
});
